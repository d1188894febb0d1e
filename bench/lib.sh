# What the bench scripts share; `source bench/lib.sh` (from the repository root).

# notes_of FILE: the trailing section of FILE that starts with a line "## Notes" (or "## Notes ...", such as
# "## Notes on this run"), from that line to the end; nothing when FILE or such a line is missing.
notes_of() {
  [ -f "$1" ] || return 0
  awk '/^## Notes( |$)/ { keep = 1 } keep' "$1"
}

# tee_keeping_notes FILE: stdin to stdout and, once stdin ends, to FILE, followed by the notes FILE had then
# (notes_of, after one blank line): the tables of a results file are rewritten, the notes written by hand
# below them stay. FILE is not touched before stdin ends, so notes added while a benchmark runs are kept too,
# and a benchmark interrupted with Ctrl-C leaves FILE as it was. (A subshell: its trap is its own.)
tee_keeping_notes() (
  file=$1
  new=$(mktemp)
  # shellcheck disable=SC2064  # the name is fixed now
  trap "rm -f '$new'" EXIT
  tee "$new"
  notes=$(notes_of "$file")
  if [ -n "$notes" ]; then printf '\n%s\n' "$notes" >> "$new"; fi
  cat "$new" > "$file"
)

# summary_ok DIR: true when DIR/summary.json says its run ended well: "status": "ok", or no status (written
# before drench run wrote a summary for failed and interrupted runs too).
summary_ok() {
  [ -f "$1/summary.json" ] &&
    python3 -c 'import json, sys; sys.exit(json.load(open(sys.argv[1])).get("status", "ok") != "ok")' \
      "$1/summary.json" 2> /dev/null
}
