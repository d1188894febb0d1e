#!/usr/bin/env bash
# Energy bench (issues 12 and 13): the hard cases of bench/energy/*.json and the examples at several time
# steps, each through `drench run` on shared memory, one after another; speed and the energy ledger read back
# from every run's summary.json into bench/results/energy.md.
#   bench/energy.sh           run every case, then write the report
#   bench/energy.sh report    only rewrite the report from the runs already in $EDIR
# EDIR (default /tmp/energy) holds the run folders; RUN_TIMEOUT (default 300 s) stops a run that hangs
# (exit 124 / 137 in the table); CASES (a grep -E pattern) selects rows by name; APPEND=1 keeps the rows
# already in $EDIR (rerunning only the selected ones) instead of starting a new table.
set -uo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bin=build/bin/drench
edir=${EDIR:-/tmp/energy}
mode=${1:-full}
run_timeout=${RUN_TIMEOUT:-300}
cases=${CASES:-.}
out=bench/results/energy.md
mkdir -p bench/results "$edir"

# name | scene | --set arguments (space separated)
matrix() {
  echo "jet_floor dfsph dt0.001|bench/energy/jet_floor.json|"
  echo "jet_floor pcisph dt0.001|bench/energy/jet_floor.json|participants.water.pressure_solver=pcisph"
  for dt in 0.001 0.005 0.01; do
    echo "v_shape dt$dt|bench/energy/v_shape.json|time.dt=$dt"
  done
  echo "v_shape pcisph dt0.005|bench/energy/v_shape.json|time.dt=0.005 participants.water.pressure_solver=pcisph"
  echo "plate_pool dt0.005|bench/energy/plate_pool.json|"
  for a in 0.1 0.02 1.0; do
    for dt in 0.001 0.005; do
      echo "drop_on_cloth areal$a dt$dt|bench/energy/drop_on_cloth.json|participants.cloth.areal_density=$a time.dt=$dt"
    done
  done
  for dt in 0.001 0.005; do
    echo "jet_on_cloth areal0.1 dt$dt|examples/jet_on_cloth.json|participants.cloth.areal_density=0.1 time.dt=$dt"
  done
  echo "jet_on_cloth areal1.0 dt0.001|examples/jet_on_cloth.json|participants.cloth.areal_density=1.0"
  # Implicit coupling windows (issue 13): the light drops with both accelerations, and the jet.
  for acc in iqn-ils aitken; do
    for a in 0.1 0.02; do
      for dt in 0.001 0.005; do
        echo "drop_on_cloth implicit $acc areal$a dt$dt|bench/energy/drop_on_cloth.json|coupling.scheme=implicit coupling.acceleration=$acc participants.cloth.areal_density=$a time.dt=$dt"
      done
    done
  done
  echo "jet_on_cloth implicit iqn-ils areal0.1 dt0.001|examples/jet_on_cloth.json|coupling.scheme=implicit"
}

if [ "$mode" != report ]; then
  if [ "${APPEND:-0}" = 1 ] && [ -f "$edir/runs.tsv" ]; then
    echo "; rows appended $(date -u '+%Y-%m-%d %H:%M:%S UTC') load=$(cut -d' ' -f1-3 /proc/loadavg)" >> "$edir/meta.txt"
  else
    : > "$edir/runs.tsv"
    echo "date=$(date -u '+%Y-%m-%d %H:%M:%S UTC') load=$(cut -d' ' -f1-3 /proc/loadavg)" > "$edir/meta.txt"
  fi
  while IFS='|' read -r name scene sets; do
    echo "$name" | grep -Eq "$cases" || continue
    dir="$edir/${name// /_}"
    rm -rf "$dir"
    args=(run "$scene" --out "$dir" --quiet)
    for s in $sets; do args+=(--set "$s"); done
    echo ">> $bin ${args[*]}" >&2
    t0=$(date +%s.%N)
    timeout -k 10 "$run_timeout" "$bin" "${args[@]}" > "$dir.stdout" 2>&1
    rc=$?
    t1=$(date +%s.%N)
    grep -v -F "$(printf '%s\t' "$name")" "$edir/runs.tsv" > "$edir/runs.tsv.tmp" || true
    mv "$edir/runs.tsv.tmp" "$edir/runs.tsv"
    printf '%s\t%s\t%s\t%s\t%s\n' "$name" "$scene" "$sets" "$rc" "$(python3 -c "print(f'{$t1-$t0:.1f}')")" >> "$edir/runs.tsv"
    echo "   rc=$rc" >&2
  done < <(matrix)
fi

EDIR="$edir" CPU="$(lscpu | sed -n 's/^Model name: *//p' | head -1)" NPROC="$(nproc)" python3 - <<'PY' | tee_keeping_notes "$out" > /dev/null
import json, os
edir = os.environ["EDIR"]
runs = [l.rstrip("\n").split("\t") for l in open(os.path.join(edir, "runs.tsv")) if l.strip()]
meta = " ".join(open(os.path.join(edir, "meta.txt")).read().split())
def g(d, *path):
    for p in path:
        if not isinstance(d, dict) or p not in d or d[p] is None:
            return None
        d = d[p]
    return d
def f(x, fmt="{:.3g}"):
    return "–" if x is None else fmt.format(x)
print("# Energy: speed against the energy bound, cloth stretch and energy excess, beside the cost\n")
print(f"Produced by `bench/energy.sh` ({meta}; {os.environ['CPU']}, {os.environ['NPROC']} cores, "
      "other work on the machine at the same time: timings are upper bounds). Every row is one `drench run` "
      "on shared memory; the figures are the run's summary.json.\n")
print("Columns: speed/bound = `energy.speed_bound_ratio_max` (p99) — the fastest particle over "
      "sqrt(v_in² + 2|g|(y_top − y)) over every particle after every window (1 in steady inviscid flow; goal ≤ 1.2, "
      "bar 1.5); stretch = `energy.cloth_stretch_max` (longest edge over its rest length, every window); excess = "
      "`energy.excess_relative_max` (the largest excess of the total energy over what came in, relative to what "
      "came in; ≤ 0 when no energy entered; bar 5 %); ρ err = the fluid's largest mean density error of a window; "
      "ms/window = wall time of the whole run over its windows; coupling = median (p99) ms per window; "
      "fail-safe = impact zones formed.\n")
print("| case | exit | windows | particles max | leaks | speed/bound max (p99) | stretch | excess | ρ err | wall s | ms/window | coupling ms median (p99) | fail-safe zones |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for name, scene, sets, rc, secs in runs:
    p = os.path.join(edir, name.replace(" ", "_"), "summary.json")
    s = json.load(open(p)) if os.path.exists(p) else {}
    e = s.get("energy", {}) or {}
    w = s.get("windows")
    water = g(s, "solvers", "water") or {}
    excess = e.get("excess_relative_max")
    # A run that failed or was interrupted still writes its summary: its figures cover the windows it did.
    status, failure = s.get("status"), s.get("failure") or {}
    if status not in (None, "ok"):
        rc = f"{rc} ({status}{': ' + str(failure.get('participant')) if failure else ''}; figures to its end)"
    print(f"| {name} | {rc} | {f(w)} | {f(s.get('particles_max'))} | {f(s.get('leaks'))} | "
          f"{f(e.get('speed_bound_ratio_max'))} ({f(e.get('speed_bound_ratio_p99'))}) | {f(e.get('cloth_stretch_max'))} | "
          f"{'–' if excess is None else f'{100*excess:.2g} %'} | "
          f"{'–' if water.get('density_error_max') is None else '%.2g %%' % (100*water['density_error_max'])} | "
          f"{f(s.get('wall_seconds') or float(secs), '{:.1f}')} | "
          f"{f(1e3*s['wall_seconds']/w if s.get('wall_seconds') and w else None)} | "
          f"{f(g(s, 'coupling', 'ms_per_window_median'))} ({f(g(s, 'coupling', 'ms_per_window_p99'))}) | "
          f"{f(g(s, 'coupling', 'failsafe_zones'))} |")
print("\nScenes: `bench/energy/jet_floor.json` (a 1.5 m/s jet of radius 0.03 from y = 0.15 onto a floor of boundary "
      "particles, no coupling: the scene of ../shared/data/peer-splishsplash), `bench/energy/v_shape.json` (the jet of "
      "examples/v_shape.json onto the static V, without surfaces), `bench/energy/plate_pool.json` (a 0.14 m plate driven "
      "at 4 m/s into a pool, zero gravity), `bench/energy/drop_on_cloth.json` (a 4 cm cube of water dropped from "
      "5–9 cm onto a corner-pinned 0.3 m cloth), `examples/jet_on_cloth.json` (the paper's Figure 3 scene, 0.5 s).")
PY
echo "wrote $out" >&2
