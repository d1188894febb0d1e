#!/usr/bin/env bash
# Energy ensemble (issue 12): the fastest particle over its energy bound is one particle of one run, and a jet
# moved by a fraction of a millimetre can change it several times over. Each case runs N times through
# `drench run` (shared memory): run 0 as the scene stands, runs 1..N-1 with the first emitter's centre moved in
# x and z by less than 0.4 mm (fixed offsets, the same on every machine); the distribution of
# energy.speed_bound_ratio_max over the runs goes to bench/results/energy_ensemble.md, beside the p99, the
# energy excess and the leaks.
#   bench/energy_ensemble.sh [N]    N runs per case (default 12)
# EDIR (default /tmp/energy_ensemble) holds the run folders; CASES (a grep -E pattern) selects cases by name;
# RUN_TIMEOUT (default 300 s) stops a run that hangs (its exit code, 124 or 137, leaves it out of the table).
set -uo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bin=build/bin/drench
n=${1:-12}
edir=${EDIR:-/tmp/energy_ensemble}
cases=${CASES:-.}
run_timeout=${RUN_TIMEOUT:-300}
out=bench/results/energy_ensemble.md
mkdir -p bench/results "$edir"

# name | scene | --set arguments (space separated)
matrix() {
  echo "jet_floor dt0.001|bench/energy/jet_floor.json|"
  echo "v_shape dt0.001|bench/energy/v_shape.json|"
  echo "v_shape dt0.005|bench/energy/v_shape.json|time.dt=0.005"
}

# offset K CENTER_JSON: the centre moved by run K's offset (run 0: unmoved), as a JSON array.
offset() {
  python3 -c '
import json, random, sys
k, c = int(sys.argv[1]), json.loads(sys.argv[2])
if k > 0:
    r = random.Random(1000 + k)
    c[0] += r.uniform(-4e-4, 4e-4)
    c[2] += r.uniform(-4e-4, 4e-4)
print(json.dumps(c))' "$1" "$2"
}

: > "$edir/runs.tsv"
meta="date=$(date -u '+%Y-%m-%d %H:%M:%S UTC') load=$(cut -d' ' -f1-3 /proc/loadavg)"
while IFS='|' read -r name scene sets; do
  echo "$name" | grep -Eq "$cases" || continue
  center=$(python3 -c 'import json, sys; print(json.dumps(json.load(open(sys.argv[1]))["participants"][0]["emitters"][0]["center"]))' "$scene")
  for k in $(seq 0 $((n - 1))); do
    dir="$edir/${name// /_}_$k"
    rm -rf "$dir"
    args=(run "$scene" --out "$dir" --quiet --set "participants.0.emitters.0.center=$(offset "$k" "$center")")
    for s in $sets; do args+=(--set "$s"); done
    t0=$(date +%s.%N)
    timeout -k 10 "$run_timeout" "$bin" "${args[@]}" > "$dir.log" 2>&1
    rc=$?
    t1=$(date +%s.%N)
    printf '%s\t%s\t%s\t%s\n' "$name" "$k" "$rc" "$(python3 -c "print(f'{$t1-$t0:.1f}')")" >> "$edir/runs.tsv"
    echo "$name run $k: exit $rc" >&2
  done
done < <(matrix)

python3 - "$edir" "$meta" << 'EOF' | tee_keeping_notes "$out"
import json, os, statistics, sys
edir, meta = sys.argv[1], sys.argv[2]
rows = {}
for line in open(os.path.join(edir, "runs.tsv")):
    name, k, rc, secs = line.rstrip("\n").split("\t")
    rows.setdefault(name, []).append((int(k), int(rc), float(secs)))
print("# Energy ensemble: the fastest particle over its bound across slightly moved jets\n")
print(f"Produced by `bench/energy_ensemble.sh` ({meta}). Each case is run N times through `drench run`: run 0 as "
      "the scene stands, the others with the first emitter's centre moved in x and z by less than 0.4 mm "
      "(fixed offsets). Columns: speed/bound = `energy.speed_bound_ratio_max` of each run, sorted (bar 1.5, "
      "goal 1.2); p99 = the range of `energy.speed_bound_ratio_p99` over the runs; excess = the largest "
      "`energy.excess_relative_max` (bar 5 %); leaks = summed over the runs.\n")
print("| case | runs | run 0 | speed/bound, sorted | median | runs ≤ 1.5 | p99 range | excess max | leaks | s per run |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name, runs in rows.items():
    ratios, p99, excess, leaks, first, secs = [], [], [], 0, None, []
    for k, rc, s in sorted(runs):
        path = os.path.join(edir, f"{name.replace(' ', '_')}_{k}", "summary.json")
        if rc != 0 or not os.path.exists(path):
            continue
        d = json.load(open(path))
        e = d.get("energy", {})
        ratios.append(e["speed_bound_ratio_max"])
        p99.append(e["speed_bound_ratio_p99"])
        excess.append(e["excess_relative_max"])
        leaks += int(d.get("leaks", 0))
        secs.append(s)
        if k == 0:
            first = e["speed_bound_ratio_max"]
    if not ratios:
        print(f"| {name} | 0 of {len(runs)} ended well | | | | | | | | |")
        continue
    print(f"| {name} | {len(ratios)} of {len(runs)} | {first if first is None else f'{first:.2f}'} | "
          f"{' '.join(f'{r:.2f}' for r in sorted(ratios))} | {statistics.median(ratios):.2f} | "
          f"{sum(r <= 1.5 for r in ratios)} | {min(p99):.3f}–{max(p99):.3f} | {100 * max(excess):.2g} % | {leaks} | "
          f"{statistics.median(secs):.1f} |")
EOF
