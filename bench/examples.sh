#!/usr/bin/env bash
# Examples table (issue 5): every example scene at dt in {0.001, 0.005, 0.01}, run through `drench run`,
# one after another, and the numbers read back from each run's summary.json:
# leaks, min distance / h, coupling ms per window, solver seconds, wall time. Also renders the last
# frame of the dt = 0.001 runs to docs/images/example_*.png. Writes bench/results/examples.md.
#   bench/examples.sh            run the whole matrix, render the pictures, write the table
#   bench/examples.sh report     only rewrite bench/results/examples.md from the runs already in $EXDIR
# END (default 0.2) is the simulated time of every run; EXDIR (default /tmp/ex) holds the run dirs;
# RUN_TIMEOUT (default 300 s) stops a run that hangs (SIGTERM, then SIGKILL 10 s later: exit 124 / 137).
# Needs build/bin/drench (./build.sh build), python3 (or nothing else: no numpy, no jq needed).
set -uo pipefail
cd "$(dirname "$0")/.."
bin=build/bin/drench
end=${END:-0.2}
exdir=${EXDIR:-/tmp/ex}
mode=${1:-full}
run_timeout=${RUN_TIMEOUT:-300}
out=bench/results/examples.md
mkdir -p bench/results docs/images "$exdir"

# example | variant | dt | extra --set arguments
matrix() {
  for dt in 0.001 0.005 0.01; do
    echo "jet_on_cloth||$dt|"
    echo "leak_comparison|ccd=always|$dt|"
    echo "leak_comparison|ccd=off|$dt|coupling.ccd=off"
    echo "slip_comparison|slip=free|$dt|"
    echo "slip_comparison|slip=no-slip|$dt|coupling.slip=no-slip"
    echo "v_shape||$dt|"
  done
  echo "large_step||0.01|"   # jet_on_cloth at dt = 0.01: only its own dt
}

frame_every() {   # a few frames at every dt: 0.2 s -> 20 frames
  case "$1" in 0.001) echo 10 ;; 0.005) echo 2 ;; *) echo 1 ;; esac
}

rundir() {   # example variant dt
  local suffix=""
  case "$2" in ccd=off) suffix=_ccdoff ;; slip=no-slip) suffix=_noslip ;; esac
  echo "$exdir/$1_dt$3$suffix"
}

if [ "$mode" != report ]; then
  {
    echo "start_date=$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
    echo "start_load=$(cut -d' ' -f1-3 /proc/loadavg)"
  } > "$exdir/meta.env"
  t_start=$(date +%s)
  : > "$exdir/runs.tsv"
  while IFS='|' read -r ex variant dt extra; do
    dir=$(rundir "$ex" "$variant" "$dt")
    rm -rf "$dir"
    args=(run "examples/$ex.json" --out "$dir" --set "time.dt=$dt" --set "time.end=$end"
          --set "time.frame_every=$(frame_every "$dt")" --quiet)
    [ -n "$extra" ] && args+=(--set "$extra")
    echo ">> $bin ${args[*]}" >&2
    t0=$(date +%s.%N)
    timeout -k 10 "$run_timeout" "$bin" "${args[@]}" > "$exdir/$(basename "$dir").stdout" 2>&1
    rc=$?
    t1=$(date +%s.%N)
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$ex" "$variant" "$dt" "$dir" "$rc" \
      "$(python3 -c "print(f'{$t1-$t0:.1f}')")" >> "$exdir/runs.tsv"
    echo "   rc=$rc" >&2
  done < <(matrix)
  t_end=$(date +%s)
  # Pictures: last frame of the dt = 0.001 runs.
  render() {   # dir png view
    if [ -f "$1/summary.json" ]; then
      "$bin" render "$1" -o "$2" --view "$3" --width 640 --height 480 || echo "render failed: $2" >&2
    fi
  }
  render "$exdir/jet_on_cloth_dt0.001"            docs/images/example_jet_on_cloth.png side
  render "$exdir/leak_comparison_dt0.001"         docs/images/example_leak_comparison_ccd_always.png side
  render "$exdir/leak_comparison_dt0.001_ccdoff"  docs/images/example_leak_comparison_ccd_off.png side
  render "$exdir/slip_comparison_dt0.001"         docs/images/example_slip_comparison_free.png side
  render "$exdir/slip_comparison_dt0.001_noslip"  docs/images/example_slip_comparison_noslip.png side
  render "$exdir/slip_comparison_dt0.001"         docs/images/example_slip_comparison_free_top.png top
  render "$exdir/slip_comparison_dt0.001_noslip"  docs/images/example_slip_comparison_noslip_top.png top
  render "$exdir/v_shape_dt0.001"                 docs/images/example_v_shape.png side
  {
    echo "end_date=$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
    echo "end_load=$(cut -d' ' -f1-3 /proc/loadavg)"
    echo "total_seconds=$((t_end - t_start))"
  } >> "$exdir/meta.env"
fi

# What the pictures showed when looked at (run of 2026-12-18, END = 0.2, light default cloth 0.1 kg/m²); one
# line per picture. A new run renders new pictures: look at them again and update these lines.
CAPTIONS=$(cat <<'EOC'
example_jet_on_cloth.png: side view. The jet column (the regular lattice is freshly emitted water) lands on the light cloth, which sags into a shallow V under it (edges at most 1.26x their rest length); the water spreads over the cloth and runs off its edges. Fastest particle 2.66 m/s, 1.2x its energy bound (the jet hits at about 2.3 m/s); no leaks.
example_leak_comparison_ccd_always.png: side view, ccd = always, h = 0.0002. No water passed the cloth (leaks 0); the 3 m/s jet has spread into a broad layer over the whole cloth, which is hidden under it; fastest particle 3.62 m/s, 1.19x its energy bound.
example_leak_comparison_ccd_off.png: side view, ccd = off. The whole jet has gone straight through the cloth: the cloth is the sheet at the top of the picture and the water column falls on below it (leaks 4387). This is the failure that CCD prevents.
example_slip_comparison_free.png: side view, slip = free. The jet lands on the tilted cloth (pinned at its four corners, with a crease where the jet hits), runs down the slope and drips off the low edge on the right.
example_slip_comparison_noslip.png: side view, slip = no-slip. Much the same in this view: the same jet, the water again runs off the low edge.
example_slip_comparison_free_top.png: top view, slip = free. The water has spread over a wide patch, mostly down-slope (to the right), and many particles are past the cloth's low edge.
example_slip_comparison_noslip_top.png: top view, slip = no-slip. The water stays in a tighter patch round the impact point with many nearly resting (dark blue) particles, and fewer particles are past the low edge; no-slip residual 0.021 against 0.97 with free slip.
example_v_shape.png: side view along the trough (z). The jet falls into the static V and pools at the apex. The particles drawn below the apex are not leaks: they have run out of the open ends of the trough and fall. One particle flies up at 3.2 m/s to the upper right of the jet: particles squeezed into the apex line are pushed out along it up to 2x their energy bound at this step (bench/results/energy.md).
EOC
)
export CAPTIONS

# ---- report ------------------------------------------------------------------------------------------
END="$end" EXDIR="$exdir" RUN_TIMEOUT="$run_timeout" NPROC="$(nproc)" \
CPU="$(lscpu | sed -n 's/^Model name: *//p' | head -1)" \
python3 - > "$out" <<'PY'
import json, os, glob

exdir, end = os.environ["EXDIR"], os.environ["END"]
meta = {}
for line in open(os.path.join(exdir, "meta.env")):
    k, _, v = line.rstrip("\n").partition("=")
    meta[k] = v
runs = [l.rstrip("\n").split("\t") for l in open(os.path.join(exdir, "runs.tsv")) if l.strip()]

def g(d, *path):
    for p in path:
        if not isinstance(d, dict) or p not in d:
            return None
        d = d[p]
    return d

def extent(d):
    """Bounding box of the particles in the last water frame (binary or ASCII legacy VTK), or None."""
    import struct
    frames = sorted(glob.glob(os.path.join(d, "frames", "water_*.vtk")))
    if not frames:
        return None
    b = open(frames[-1], "rb").read()
    i = b.index(b"POINTS"); j = b.index(b"\n", i)
    _, n, typ = b[i:j].split()[:3]; n = int(n)
    if n == 0:
        return None
    if b"BINARY" in b[:i]:
        v = struct.unpack_from(">%d%s" % (3 * n, "f" if typ == b"float" else "d"), b, j + 1)
    else:
        v = [float(x) for x in b[j + 1:].split()[:3 * n]]
    return os.path.basename(frames[-1]), n, [(min(v[a::3]), max(v[a::3])) for a in range(3)]

def f(x, fmt="{:.3g}"):
    return "–" if x is None else fmt.format(x)

print(f"# Examples: `drench run` on every example scene\n")
print(f"Every run: `build/bin/drench run examples/X.json --set time.dt=DT --set time.end={end} "
      f"--set time.frame_every=10|2|1 (dt 0.001|0.005|0.01) --quiet` on the shm transport, "
      f"**time.end = {end} s for all runs** (shorter than the scenes' own end, to keep the matrix short "
      f"on this machine), one run at a time. Produced by `bench/examples.sh`.\n")
print("Columns: windows = coupling windows run; leaks = particles found on the wrong side of the cloth by "
      "the independent verifier over all windows; min d/h = min over final contacts of distance / thickness; "
      "coupling ms/window = median (p99) of the coupler's time per window; solver s = `solver_seconds` "
      "of the sph (water) / cloth participant (a mesh participant has none); cloth steps not converged = "
      "`solvers.cloth.steps_not_converged` / `steps` (implicit cloth step whose CG stopped at its iteration cap); "
      "fail-safe = `coupling.failsafe_zones` (`failsafe_unresolved`); no-slip residual = `noslip_residual` (only meaningful for the slip rows); "
      "speed/bound, cloth stretch, energy excess = the energy ledger (`energy.speed_bound_ratio_max` (`_p99`), `cloth_stretch_max`, "
      "`excess_relative_max`; bench/results/energy.md says what they measure); "
      "wall s = `wall_seconds` of the whole run "
      "(for a run without summary.json: the time until it ended, in parentheses); exit = exit code of `drench run`.\n")
print("| example | variant | dt | windows | particles max | leaks | min d/h | coupling ms/window median (p99) "
      "| solver s sph / cloth | cloth steps not converged | fail-safe zones (unresolved) | no-slip residual "
      "| speed/bound max (p99) | cloth stretch | energy excess | wall s | exit |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
notes, surf = [], []
for ex, variant, dt, d, rc, secs in runs:
    s = None
    label = f"{ex} {variant}" if variant else ex
    p = os.path.join(d, "summary.json")
    if os.path.exists(p):
        try:
            s = json.load(open(p))
        except Exception as e:
            notes.append(f"- {label} dt={dt}: summary.json unreadable ({e})")
    e = extent(d)
    if e and max(max(abs(lo), abs(hi)) for lo, hi in e[2]) > 1.0:
        notes.append(f"- {label} dt={dt}: particles flew far from the scene: last frame `{e[0]}` "
                     f"({e[1]} particles) spans x {e[2][0][0]:.2f}..{e[2][0][1]:.2f}, "
                     f"y {e[2][1][0]:.2f}..{e[2][1][1]:.2f}, z {e[2][2][0]:.2f}..{e[2][2][1]:.2f} m "
                     f"(the emitter and the cloth/wall are within 0.3 m of the origin)")
    if rc != "0" or s is None:
        tail = []
        for log in sorted(glob.glob(os.path.join(d, "logs", "*.log"))):
            lines = open(log, errors="replace").read().splitlines()[-5:]
            if not lines:
                tail.append(f"  - `{os.path.basename(log)}`: (empty)")
                continue
            tail.append(f"  - `{os.path.basename(log)}`:\n" +
                        "\n".join("    `" + x + "`" for x in lines))
        so = os.path.join(exdir, os.path.basename(d) + ".stdout")
        if os.path.exists(so):
            lines = open(so, errors="replace").read().splitlines()[-5:]
            tail.append("  - stdout/stderr: (empty)" if not lines else
                        "  - stdout/stderr:\n" + "\n".join("    `" + x + "`" for x in lines))
        sd = os.path.join(d, "surface")
        if os.path.isdir(sd):
            tail.append(f"  - `surface/`: {len(os.listdir(sd))} files written "
                        f"(of {len(glob.glob(os.path.join(d, 'frames', 'water_*.vtk')))} water frames)")
        prog = os.path.join(d, "logs", "progress.json")
        if os.path.exists(prog):
            tail.append("  - `progress.json`: `" + " ".join(open(prog).read().split()) + "`")
        why = (f" (killed by the {os.environ['RUN_TIMEOUT']} s time-out of bench/examples.sh)"
               if rc in ("124", "137") else "")
        notes.append(f"- **{label} dt={dt}: exit code {rc}**{why} after {secs} s; "
                     f"summary.json {'written' if s else 'not written'}. Last log lines:\n" +
                     "\n".join(tail))
    if s is None:
        print(f"| {ex} | {variant or '–'} | {dt} | – | – | – | – | – | – | – | – | – | – | – | – | ({secs}) | {rc} |")
        continue
    sph = g(s, "solvers", "water", "solver_seconds")
    cl = g(s, "solvers", "cloth", "solver_seconds")
    # A failed or interrupted run writes its summary too: its figures cover the windows it did.
    if s.get("status") not in (None, "ok"):
        who = (s.get("failure") or {}).get("participant")
        rc = f"{rc} ({s['status']}{': ' + str(who) if who else ''}; figures to its end)"
    print(f"| {ex} | {variant or '–'} | {dt} | {s.get('windows')} | {s.get('particles_max')} | "
          f"{s.get('leaks')} | {f(s.get('min_distance_over_thickness'))} | "
          f"{f(g(s,'coupling','ms_per_window_median'), '{:.1f}')} ({f(g(s,'coupling','ms_per_window_p99'), '{:.0f}')}) | "
          f"{f(sph, '{:.1f}')} / {f(cl, '{:.1f}')} | "
          f"{f(g(s,'solvers','cloth','steps_not_converged'), '{}')} / {f(g(s,'solvers','cloth','steps'), '{}')} | "
          f"{f(g(s,'coupling','failsafe_zones'), '{}')} ({f(g(s,'coupling','failsafe_unresolved'), '{}')}) | "
          f"{f(s.get('noslip_residual'))} | "
          f"{f(g(s,'energy','speed_bound_ratio_max'))} ({f(g(s,'energy','speed_bound_ratio_p99'))}) | "
          f"{f(g(s,'energy','cloth_stretch_max'))} | "
          f"{'–' if g(s,'energy','excess_relative_max') is None else '%.2g %%' % (100 * g(s,'energy','excess_relative_max'))} | "
          f"{f(s.get('wall_seconds'), '{:.1f}')} | {rc} |")
    if "surface" in s:
        surf.append(f"| {ex} | {dt} | {g(s,'surface','frames')} | {g(s,'surface','intersections')} | "
                    f"{f(g(s,'surface','seconds_total'), '{:.1f}')} |")
print()
if surf:
    print("Surface reconstruction (scene key `surface`, contact-aware, into DIR/surface/):\n")
    print("| example | dt | surface.frames | surface.intersections | surface seconds |")
    print("|---|---|---|---|---|")
    print("\n".join(surf))
    print()
print("## Notes\n")
print("\n".join(notes) if notes else "- Every run exited with code 0.")
print()
print("## Pictures (last frame, t = 0.2 s, of the dt = 0.001 runs, "
      "`drench render DIR --width 640 --height 480`; colour = particle speed)\n")
caps = {}
for line in os.environ.get("CAPTIONS", "").splitlines():
    name, _, text = line.partition(": ")
    if text:
        caps[name.strip()] = text.strip()
for png in sorted(glob.glob("docs/images/example_*.png")):
    print(f"- ![{os.path.basename(png)}](../../{png}) `{png}`: {caps.get(os.path.basename(png), '(not described)')}")
print()
print("## Machine\n")
print(f"- {os.environ['NPROC']} cores (`nproc`), {os.environ['CPU']} (`lscpu` model name)")
print(f"- started {meta.get('start_date')}, load average {meta.get('start_load')}; "
      f"ended {meta.get('end_date')}, load average {meta.get('end_load')}")
print(f"- whole matrix (runs only, without rendering): {meta.get('total_seconds')} s")
print("- The load average was above the core count: other work shared the machine, so wall and ms "
      "numbers are upper bounds of what a quiet machine gives." if
      float((meta.get('start_load') or '0').split()[0]) > float(os.environ['NPROC']) or
      float((meta.get('end_load') or '0').split()[0]) > float(os.environ['NPROC']) else "")
PY
echo "wrote $out" >&2
