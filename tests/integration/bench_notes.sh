#!/usr/bin/env bash
# bench/lib.sh's tee_keeping_notes, which bench/coupling.sh and bench/surface.sh write their results files
# with: on a tiny fake table, the "## Notes" section below the tables is kept (twice in a row, unchanged),
# a file without one gets none, a heading that only looks like it is not one, and both scripts use it; and
# summary_ok, which bench/study.sh resumes with.
set -euo pipefail
root=$1
source "$root/bench/lib.sh"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
expect_file() {  # FILE EXPECTED-TEXT
  [ "$(cat "$1")" = "$2" ] || fail "$1 is"$'\n'"$(cat "$1")"$'\n'"--- expected"$'\n'"$2"
}
table=$'| a | b |\n|---|---|\n| 1 | 2 |'

# Notes below an old table: the new table, one blank line, the notes as they were; stdout has the table only.
printf '| old |\n|---|\n\n## Notes\n\nWritten by hand.\n\n- a list\n' > "$dir/r.md"
out=$(printf '%s\n' "$table" | tee_keeping_notes "$dir/r.md")
[ "$out" = "$table" ] || fail "stdout is '$out'"
kept="$table"$'\n\n## Notes\n\nWritten by hand.\n\n- a list'
expect_file "$dir/r.md" "$kept"
# Rewritten again: the same file, no blank line piles up.
printf '%s\n' "$table" | tee_keeping_notes "$dir/r.md" > /dev/null
expect_file "$dir/r.md" "$kept"

# "## Notes on this run" (bench/results/coupling.md's heading) starts the notes too.
printf '| old |\n\n## Notes on this run\n\nMeasured by hand.\n' > "$dir/c.md"
printf '%s\n' "$table" | tee_keeping_notes "$dir/c.md" > /dev/null
expect_file "$dir/c.md" "$table"$'\n\n## Notes on this run\n\nMeasured by hand.'

# Negative controls: no notes section, a heading that is not "## Notes", no file at all: the table alone.
printf '| old |\n\nNotes without a heading.\n## Notesworthy\n' > "$dir/n.md"
printf '%s\n' "$table" | tee_keeping_notes "$dir/n.md" > /dev/null
expect_file "$dir/n.md" "$table"
printf '%s\n' "$table" | tee_keeping_notes "$dir/new.md" > /dev/null
expect_file "$dir/new.md" "$table"

# summary_ok (bench/study.sh resumes with it): a run that ended well, or a summary from before "status".
mkdir -p "$dir/ok" "$dir/old" "$dir/failed" "$dir/none"
echo '{"status": "ok", "windows": 3}' > "$dir/ok/summary.json"
echo '{"windows": 3}' > "$dir/old/summary.json"
echo '{"status": "failed", "windows": 1}' > "$dir/failed/summary.json"
summary_ok "$dir/ok" || fail "summary_ok refuses status ok"
summary_ok "$dir/old" || fail "summary_ok refuses a summary without status"
! summary_ok "$dir/failed" || fail "summary_ok takes status failed"
! summary_ok "$dir/none" || fail "summary_ok takes a folder without summary.json"

# Both benchmarks write their results through it.
for s in coupling surface; do
  grep -q '^source bench/lib.sh$' "$root/bench/$s.sh" || fail "bench/$s.sh does not source bench/lib.sh"
  grep -q "} | tee_keeping_notes \"\$out\"\$" "$root/bench/$s.sh" || fail "bench/$s.sh does not use tee_keeping_notes"
done
echo "bench notes kept"
