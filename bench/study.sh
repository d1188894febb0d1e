#!/usr/bin/env bash
# Speed against error (issue 14): `drench study` over the time step on the examples jet_on_cloth,
# slip_comparison and v_shape and the hard case bench/energy/drop_on_cloth.json, shortened to END seconds
# (default 0.2), each against a reference at half the smallest step; writes bench/results/study.md with the
# tables and bench/results/study_<case>.png.
#   bench/study.sh           run every study (resumable: finished runs in $SDIR are not rerun), then the report
#   bench/study.sh report    only rewrite the report from the studies already in $SDIR
# SDIR (default /tmp/study) holds the studies; DTS (default 0.004,0.002,0.001) the time steps; CASES (a grep -E
# pattern) selects cases by name; STUDY_TIMEOUT (default 900 s) stops a study that hangs.
set -uo pipefail
cd "$(dirname "$0")/.."
bin=build/bin/drench
sdir=${SDIR:-/tmp/study}
mode=${1:-full}
end=${END:-0.2}
dts=${DTS:-0.004,0.002,0.001}
cases=${CASES:-.}
study_timeout=${STUDY_TIMEOUT:-900}
out=bench/results/study.md
mkdir -p bench/results "$sdir"

# name | scene
matrix() {
  echo "jet_on_cloth|examples/jet_on_cloth.json"
  echo "slip_comparison|examples/slip_comparison.json"
  echo "v_shape|examples/v_shape.json"
  echo "drop_on_cloth|bench/energy/drop_on_cloth.json"
}

if [ "$mode" != report ]; then
  echo "date=$(date -u '+%Y-%m-%d %H:%M:%S UTC') load=$(cut -d' ' -f1-3 /proc/loadavg) end=$end dts=$dts" > "$sdir/meta.txt"
  while IFS='|' read -r name scene; do
    echo "$name" | grep -Eq "$cases" || continue
    echo ">> $bin study $scene --vary time.dt=$dts --set time.end=$end --out $sdir/$name" >&2
    t0=$(date +%s)
    timeout -k 10 "$study_timeout" "$bin" study "$scene" --vary "time.dt=$dts" --set "time.end=$end" \
      --out "$sdir/$name" > "$sdir/$name.stdout" 2> "$sdir/$name.stderr"
    rc=$?
    echo "$name $rc $(( $(date +%s) - t0 ))" >> "$sdir/meta.txt"
    echo "   rc=$rc" >&2
  done < <(matrix)
fi

for name in $(matrix | cut -d'|' -f1); do
  [ -f "$sdir/$name/study.png" ] && cp "$sdir/$name/study.png" "bench/results/study_$name.png"
done

SDIR="$sdir" CPU="$(lscpu | sed -n 's/^Model name: *//p' | head -1)" NPROC="$(nproc)" python3 - "$(matrix | cut -d'|' -f1)" > "$out" <<'PY'
import json, os, sys
sdir = os.environ["SDIR"]
names = sys.argv[1].split()
meta = open(os.path.join(sdir, "meta.txt")).read().split("\n")
def f(x, fmt="{:.3g}"):
    return "–" if x is None else fmt.format(x)
def pct(x):
    return "–" if x is None else f"{100*x:.3g} %"
print("# Speed against error: `drench study` over the time step\n")
print(f"Produced by `bench/study.sh` ({meta[0]}; {os.environ['CPU']}, {os.environ['NPROC']} cores, other work on "
      "the machine at the same time: timings are upper bounds). Each case is one `drench study SCENE --vary "
      "time.dt=... --set time.end=...`: every run a `drench run` on shared memory, one after another, against a "
      "reference run at half the smallest step (the study's default), compared at common frame times. "
      "Columns (docs/study.md): rms/sag and max/sag = the cloth's displacement from the reference (RMS and largest "
      "over the vertices, the largest over the frame times) over the reference's sag (largest vertical displacement "
      "of its cloth); centroid and front = the fluid's centre of mass and its most advanced particle along gravity, "
      "distance from the reference's (mm); speed/bound, stretch and excess = the run's energy ledger "
      "(`energy.speed_bound_ratio_max`, `cloth_stretch_max`, `excess_relative_max`).\n")
for name in names:
    p = os.path.join(sdir, name, "study.json")
    print(f"## {name}\n")
    if not os.path.exists(p):
        print("No study.json (the study did not finish; see its .stderr).\n")
        continue
    st = json.load(open(p))
    ref = st["reference"]
    sag = (ref.get("scales") or {}).get("sag")
    print(f"Reference: Δt = {ref['dt']} s, {ref['windows']} windows, {f(ref['wall_seconds'], '{:.1f}')} s wall, "
          f"leaks {ref['leaks']}; sag {f(None if sag is None else 1e3*sag)} mm. Frames compared every "
          f"{st['frame_interval']:.3g} s.\n")
    print("| Δt (s) | wall s | ms/window | leaks | min dist / h | rms/sag | max/sag | centroid mm | front mm | speed/bound | stretch | excess |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = sorted(st["runs"], key=lambda r: r["dt"])
    for r in rows + [dict(ref, errors=None, name="reference")]:
        e = r.get("errors") or {}
        en = r.get("energy") or {}
        w = r.get("windows")
        ws = r.get("wall_seconds")
        mm = lambda x: None if x is None else 1e3 * x
        label = f"{r['dt']:g}" + (" (reference)" if r["name"] == "reference" else "")
        print(f"| {label} | {f(ws, '{:.1f}')} | {f(1e3*ws/w if ws and w else None)} | {f(r.get('leaks'))} | "
              f"{f(r.get('min_distance_over_thickness'))} | {pct(e.get('cloth_displacement_rms_relative'))} | "
              f"{pct(e.get('cloth_displacement_max_relative'))} | {f(mm(e.get('fluid_centroid')))} | "
              f"{f(mm(e.get('fluid_front')))} | {f(en.get('speed_bound_ratio_max'))} | {f(en.get('cloth_stretch_max'))} | "
              f"{pct(en.get('excess_relative_max'))} |")
    order = st.get("order", {}).get("time.dt", {})
    if order:
        between = [f"{a:g}–{b:g}" for a, b in zip(order["dt"], order["dt"][1:])]
        print("\nObserved order in Δt (log-log slope between successive steps, " + ", ".join(between) + " s):\n")
        for m in ("cloth_displacement_rms", "cloth_displacement_max", "cloth_momentum", "fluid_centroid", "fluid_front"):
            if m in order and any(x is not None for x in order[m]):
                print(f"- {m}: " + ", ".join(f(x, "{:.2f}") for x in order[m]))
    h = ref.get("halving")
    if h and h.get("errors"):
        he = h["errors"]
        print(f"\nThe reference's own Δt-halving difference (the run at {h['dt']:g} s against it): rms/sag "
              f"{pct(he.get('cloth_displacement_rms_relative'))}, centroid {f(None if he.get('fluid_centroid') is None else 1e3*he['fluid_centroid'])} mm.")
    ok = [r for r in rows if (r.get("errors") or {}).get("cloth_displacement_max_relative") is not None
          and r["errors"]["cloth_displacement_max_relative"] <= 0.05]
    if sag is not None:
        if ok:
            best = max(ok, key=lambda r: r["dt"])
            print(f"\nLargest Δt whose cloth error (max over vertices) stays within 5 % of the sag: {best['dt']:g} s, "
                  f"{best['wall_seconds']:.1f} s wall.")
        else:
            print("\nNo Δt of this grid keeps the cloth error (max over vertices) within 5 % of the sag.")
    if os.path.exists(os.path.join("bench", "results", f"study_{name}.png")):
        print(f"\n![{name}: error against wall time](study_{name}.png)")
    print()
print("The paper (Huber et al. 2015, Table 1) gives only timings: the Figure 3 scene (≈15K particles, 6300 cloth "
      "faces, Δt = h = 0.001) took 25.30 s for 500 windows (50.6 ms per window) on an Intel i7-2600, with no error "
      "against a reference; jet_on_cloth above is that scene, shortened.\n")
print("Not measured here: the boundary-particle baseline (`coupling.method: boundary_particles`, issue 14) does not "
      "exist in drench yet, so there is no comparison of methods at equal error.")
PY
echo "wrote $out" >&2
