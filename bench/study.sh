#!/usr/bin/env bash
# Speed against error (issue 14): `drench study` over the time step and the coupling method on the examples
# jet_on_cloth, slip_comparison and v_shape and the hard case bench/energy/drop_on_cloth.json, shortened to END
# seconds (default 0.2). Per case two studies in one folder:
#   1. --vary coupling.method=impulse,boundary_particles --vary time.dt=DTS: both methods against the impulse
#      method at half the smallest step (the study's default reference); kept as study_vs_impulse.json;
#   2. --vary coupling.method=boundary_particles --vary time.dt=DTS: the baseline's runs again (resumed, not
#      rerun) against the baseline at half the smallest step (its own convergence); study.json.
# Writes bench/results/study.md with the tables and bench/results/study_<case>.png.
#   bench/study.sh           run every study (resumable: finished runs in $SDIR are not rerun), then the report
#   bench/study.sh report    only rewrite the report from the studies already in $SDIR
# Then, for the leaks at large steps, one `drench run` per case, method and Δt of LEAK_DTS (default 0.01,0.02) into
# $SDIR/leaks/<case>_<method>_<dt>.
# SDIR (default /tmp/study) holds the studies; DTS (default 0.004,0.002,0.001) the time steps; CASES (a grep -E
# pattern) selects cases by name; STUDY_TIMEOUT (default 1800 s) stops a study that hangs.
set -uo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bin=build/bin/drench
sdir=${SDIR:-/tmp/study}
mode=${1:-full}
end=${END:-0.2}
dts=${DTS:-0.004,0.002,0.001}
leak_dts=${LEAK_DTS:-0.01,0.02}
cases=${CASES:-.}
study_timeout=${STUDY_TIMEOUT:-1800}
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
    for methods in impulse,boundary_particles boundary_particles; do
      echo ">> $bin study $scene --vary coupling.method=$methods --vary time.dt=$dts --set time.end=$end --out $sdir/$name" >&2
      t0=$(date +%s)
      timeout -k 10 "$study_timeout" "$bin" study "$scene" --vary "coupling.method=$methods" --vary "time.dt=$dts" \
        --set "time.end=$end" --out "$sdir/$name" > "$sdir/$name.$methods.stdout" 2> "$sdir/$name.$methods.stderr"
      rc=$?
      echo "$name $methods $rc $(( $(date +%s) - t0 ))" >> "$sdir/meta.txt"
      echo "   rc=$rc" >&2
      [ "$methods" = boundary_particles ] || { cp "$sdir/$name/study.json" "$sdir/$name/study_vs_impulse.json"; cp "$sdir/$name/study.png" "$sdir/$name/study_vs_impulse.png"; } 2>/dev/null
    done
    for m in impulse boundary_particles; do
      for dt in ${leak_dts//,/ }; do
        d="$sdir/leaks/${name}_${m}_$dt"
        summary_ok "$d" && continue
        timeout -k 10 "$study_timeout" "$bin" run "$scene" --out "$d" --quiet --set "coupling.method=$m" \
          --set "time.dt=$dt" --set "time.end=$end" > /dev/null 2> "$d.stderr"
      done
    done
  done < <(matrix)
fi

for name in $(matrix | cut -d'|' -f1); do
  [ -f "$sdir/$name/study_vs_impulse.png" ] && cp "$sdir/$name/study_vs_impulse.png" "bench/results/study_$name.png"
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
def load(p):
    return json.load(open(p)) if os.path.exists(p) else None
def summary(run):
    p = run.get("summary") or os.path.join(run.get("dir", ""), "summary.json")
    return load(p) or {}
def measure(st):  # the study's own choice (docs/study.md, study.png): the cloth's RMS over its sag, else the fluid
    has_cloth = any((r.get("errors") or {}).get("cloth_displacement_rms_relative") is not None for r in st["runs"])
    return ("cloth_displacement_rms_relative", pct, "rms/sag") if has_cloth else ("fluid_centroid", lambda x: f(None if x is None else 1e3 * x), "centroid mm")
def method(r):
    return r["settings"].get("coupling.method", "impulse")
print("# Speed against error: the impulse method against the boundary-particle baseline\n")
print(f"Produced by `bench/study.sh` ({meta[0]}; {os.environ['CPU']}, {os.environ['NPROC']} cores, other work on "
      "the machine at the same time: timings are upper bounds, and runs of one study are comparable only roughly). "
      "Per case two `drench study` runs in one folder (bench/study.sh): (1) `--vary coupling.method=impulse,"
      "boundary_particles --vary time.dt=...`: both methods against the **impulse method at half the smallest step** "
      "(the study's default reference, column *vs impulse ref*); (2) `--vary coupling.method=boundary_particles "
      "--vary time.dt=...`: the baseline's runs again (resumed, not rerun) against the **baseline at half the smallest "
      "step** (its own convergence, column *own ref*; for the impulse method its own reference is (1)'s). Every run "
      "is a `drench run` on shared memory, one at a time. The error is the cloth's RMS displacement over the reference's "
      "sag where the scene has a cloth, else the fluid centroid's distance (mm); the other columns as in docs/study.md. "
      "The baseline (`coupling.method: boundary_particles`, docs/method.md) samples the cloth at the fluid's spacing "
      "(5 mm) and counts the samples in the DFSPH solve; it has no repulsion, no CCD and no thickness (the fluid keeps "
      "about one particle spacing from the cloth, the impulse method h = 1 mm), so the two methods converge to "
      "different answers: the error against the impulse reference does not fall below that gap.\n")
rows_all = []
for name in names:
    print(f"## {name}\n")
    a = load(os.path.join(sdir, name, "study_vs_impulse.json"))
    b = load(os.path.join(sdir, name, "study.json"))
    if not a or not b or "runs" not in a or "runs" not in b:
        print("No complete pair of studies (see its .stderr in the study folder).\n")
        continue
    key, fmt, label = measure(a)
    own = {r["name"]: r for r in b["runs"]}
    ra, rb = a["reference"], b["reference"]
    print(f"References: impulse Δt = {ra['dt']} s, {f(ra['wall_seconds'], '{:.1f}')} s wall, leaks {ra['leaks']}; "
          f"baseline Δt = {rb['dt']} s, {f(rb['wall_seconds'], '{:.1f}')} s wall, leaks {rb['leaks']}. "
          f"Error: {label}.\n")
    print(f"| method | Δt (s) | wall s | ms/window | coupling s | fluid s | cloth s | leaks | {label} vs impulse ref | {label} own ref | speed/bound | stretch | excess |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    runs = sorted(a["runs"], key=lambda r: (method(r) != "impulse", r["dt"]))
    table = []
    for r in runs:
        e = r.get("errors") or {}
        m = method(r)
        e_own = e.get(key) if m == "impulse" else (own.get(r["name"], {}).get("errors") or {}).get(key)
        s = summary(r)
        sol = s.get("solvers", {})
        w, ws = r.get("windows"), r.get("wall_seconds")
        en = r.get("energy") or {}
        print(f"| {m} | {r['dt']:g} | {f(ws, '{:.1f}')} | {f(1e3*ws/w if ws and w else None)} | "
              f"{f(s.get('coupling', {}).get('seconds_total'))} | {f(sol.get('water', {}).get('solver_seconds'))} | "
              f"{f(sol.get('cloth', {}).get('solver_seconds'))} | {f(r.get('leaks'))} | {fmt(e.get(key))} | {fmt(e_own)} | "
              f"{f(en.get('speed_bound_ratio_max'))} | {f(en.get('cloth_stretch_max'))} | {pct(en.get('excess_relative_max'))} |")
        table.append((m, r["dt"], ws, r.get("leaks"), e.get(key), e_own))
    for m, ref in (("impulse", ra), ("boundary_particles", rb)):
        print(f"| {m} (reference) | {ref['dt']:g} | {f(ref['wall_seconds'], '{:.1f}')} | "
              f"{f(1e3*ref['wall_seconds']/ref['windows'] if ref.get('windows') else None)} | – | – | – | {f(ref.get('leaks'))} | – | – | "
              f"{f((ref.get('energy') or {}).get('speed_bound_ratio_max'))} | {f((ref.get('energy') or {}).get('cloth_stretch_max'))} | "
              f"{pct((ref.get('energy') or {}).get('excess_relative_max'))} |")
    # At equal error: for each baseline run, the fastest impulse run whose error (own reference) is no larger.
    imp = [t for t in table if t[0] == "impulse" and t[5] is not None and t[2]]
    print()
    for m, dt, ws, leaks, e_imp, e_own in table:
        if m != "boundary_particles" or e_own is None or not ws:
            continue
        ok = [t for t in imp if t[5] <= e_own]
        if ok:
            best = min(ok, key=lambda t: t[2])
            x = ws / best[2]
            print(f"- baseline at Δt {dt:g} ({fmt(e_own)}, {ws:.1f} s, {leaks} leaks): the impulse method reaches that error "
                  f"or less at Δt {best[1]:g} in {best[2]:.1f} s: **{x:.2g}x** " + ("faster" if x >= 1 else "slower") +
                  (" (goal 3x met)" if x >= 3 else " (goal 3x not met)"))
            rows_all.append((name, dt, e_own, ws, leaks, best[1], best[5], best[2], x, fmt))
        else:
            best = min(imp, key=lambda t: t[5]) if imp else None
            print(f"- baseline at Δt {dt:g} ({fmt(e_own)}, {ws:.1f} s, {leaks} leaks): no impulse run of this grid is that "
                  f"close to its own reference" + (f" (its best: {fmt(best[5])} at Δt {best[1]:g}, {best[2]:.1f} s)" if best else ""))
            rows_all.append((name, dt, e_own, ws, leaks, None, None, None, None, fmt))
    if os.path.exists(os.path.join("bench", "results", f"study_{name}.png")):
        print(f"\n![{name}: error against wall time (study (1): along Δt for the impulse method, and the method at the largest Δt)](study_{name}.png)")
    print()
print("## Leaks at large steps\n")
print("One `drench run` per case, method and Δt (bench/study.sh, LEAK_DTS), same end time; leaks counted by the "
      "independent verifier over every window (DESIGN's bar: 0 at Δt 0.001 and at 10 times that).\n")
print("| case | method | Δt (s) | windows | leaks | wall s | speed/bound | stretch |")
print("|---|---|---|---|---|---|---|---|")
ldir = os.path.join(sdir, "leaks")
for name in names:
    for m in ("impulse", "boundary_particles"):
        for d in sorted((x for x in (os.listdir(ldir) if os.path.isdir(ldir) else []) if x.startswith(f"{name}_{m}_")),
                        key=lambda x: float(x.rsplit("_", 1)[1])):
            s = load(os.path.join(ldir, d, "summary.json"))
            if not isinstance(s, dict):
                continue
            en = s.get("energy") or {}
            w = s.get("windows") if s.get("status", "ok") == "ok" else f"{s.get('windows')} ({s['status']})"
            print(f"| {name} | {m} | {d.rsplit('_', 1)[1]} | {w} | {s.get('leaks')} | "
                  f"{f(s.get('wall_seconds'), '{:.1f}')} | {f(en.get('speed_bound_ratio_max'))} | {f(en.get('cloth_stretch_max'))} |")
print()
print("## At equal error\n")
print("Each baseline run against the fastest impulse run of the same case whose error (each against its own "
      "reference) is no larger; x = baseline wall time / impulse wall time. The goal of issue 14: x ≥ 3.\n")
print("| case | baseline Δt | its error | its wall s | its leaks | impulse Δt | its error | its wall s | x |")
print("|---|---|---|---|---|---|---|---|---|")
for name, dt, e, ws, leaks, idt, ie, iws, x, fmt in rows_all:
    print(f"| {name} | {dt:g} | {fmt(e)} | {ws:.1f} | {leaks} | {f(idt, '{:g}')} | {fmt(ie)} | {f(iws, '{:.1f}')} | {f(x, '{:.2g}')} |")
print()
met = [r for r in rows_all if r[8] is not None and r[8] >= 3]
compared = [r for r in rows_all if r[8] is not None]
print(f"The goal (x ≥ 3) is met in {len(met)} of the {len(compared)} comparisons that have an impulse run at equal "
      f"error; {len(rows_all) - len(compared)} baseline runs have none (their error against their own reference is "
      "below every impulse run's against its own).\n")
print("How to read this (written for the run recorded above, 2026-12-18): at these steps both methods' errors are "
      "dominated by the time step (the splash of the jet or the drop is far from the asymptotic range, docs/study.md), "
      "so at each Δt the two methods are within a few points of each other, and their wall times are about equal: "
      "the baseline saves the coupler's CCD (its coupling seconds are the sampling and the impulse distribution) but "
      "pays in the fluid (12.8K samples on the 56 x 56 cloth in every neighbour search and pressure iteration), and "
      "the cloth solver, the same in both, is the largest part of either. **The impulse method is not 3x faster than "
      "the baseline at equal error on these cases** (x from about 0.5 to 1.7). Where the baseline loses is what the "
      "error columns do not show: it leaks where the impulse method does not (the jet onto the static V: 15–26 "
      "crossings at every Δt down to the reference's 0.0005, 24–33 at Δt 0.01–0.02; the jet onto the cloth 64 at Δt 0.02, "
      "slip_comparison 5 and 15 at 0.01 and 0.02: the table above), its fastest particles run further above their "
      "energy bound (speed/bound 1.3–2.2 against 1.0–1.4, but 1.96 for the impulse method's V at Δt 0.001), it keeps the fluid about one "
      "particle spacing from the cloth instead of h (the paper's §3.5: no thickness to control), and on "
      "slip_comparison it gains up to 3 % energy (the samples move with their velocity at the window's start while "
      "the cloth answers within the window). The baseline here is Akinci boundary particles inside drench's own "
      "DFSPH with CFL sub-steps; a fluid that took one step per window would leak far more.\n")
print("## The paper's Table 1 beside ours\n")
print("Huber et al. 2015, Table 1: computation times (s) for 0.5 s of the Figure 3 scene (≈15K particles, 6300 cloth "
      "faces, Δt = 0.001) on an Intel i7-2600, by cloth thickness h; the paper reports no error and no baseline. "
      "Ours: `jet_on_cloth` (that scene) at h = 0.001 and the Δt of the study, shortened to 0.2 s and scaled by 2.5 to "
      "0.5 s; cloth and fluid = the solvers' own seconds (`solvers.<name>.solver_seconds`), coupling = the daemon's "
      "(`coupling.seconds_total`; for the baseline the sampling and the impulse distribution only, its boundary work "
      "is inside the fluid's seconds).\n")
print("| source | h (m) | Δt (s) | no-slip | cloth s | fluid s | coupling s |")
print("|---|---|---|---|---|---|---|")
for h, ns, c, fl, cp in ((0.0005, "no", 26.83, 2.97, 29.32), (0.001, "no", 26.34, 2.95, 25.30),
                         (0.001, "yes", 27.04, 3.21, 21.37), (0.005, "no", 27.73, 3.66, 7.21)):
    print(f"| paper, Table 1 | {h:g} | 0.001 | {ns} | {c} | {fl} | {cp} |")
a = load(os.path.join(sdir, "jet_on_cloth", "study_vs_impulse.json"))
if a and "runs" in a:
    for r in sorted(a["runs"], key=lambda r: (method(r) != "impulse", r["dt"])):
        s = summary(r)
        k = 0.5 / s["simulated_time"] if s.get("simulated_time") else None
        sol = s.get("solvers", {})
        sc = lambda x: None if x is None or k is None else k * x
        print(f"| drench, {method(r)} | 0.001 | {r['dt']:g} | no | {f(sc(sol.get('cloth', {}).get('solver_seconds')), '{:.2f}')} | "
              f"{f(sc(sol.get('water', {}).get('solver_seconds')), '{:.2f}')} | {f(sc(s.get('coupling', {}).get('seconds_total')), '{:.2f}')} |")
print()
PY
echo "wrote $out" >&2
