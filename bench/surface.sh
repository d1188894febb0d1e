#!/usr/bin/env bash
# Surface-reconstruction benchmark: `drench reconstruct` plain and contact-aware, sparse (the default: field
# and marching cubes over the occupied blocks) against `--dense` (the first implementation, whole grid), on
# the frames of a jet-on-cloth-like scene (`drench bench-coupling`: particles raining onto a pinned, sagging
# sheet of ~6,300 faces) at 15K, 60K and 240K particles, at the paper's MC cell size 0.004 (r = 0.0025,
# -c 1.6, -l 2). Speed, intersection counts and whether both paths gave the same surface, side by side, as
# Markdown on stdout (also written to bench/results/surface.md).
#   bench/surface.sh                      everything (about 15 minutes on 2 cores)
#   PARTICLES="15000" REPS=1 bench/surface.sh   a subset
# REPS (default 3): runs per frame and mode, the fastest counts. THREADS (default: all cores) sets
# OMP_NUM_THREADS; the scaling table also runs 1 thread. FRAMES (default "00000 ... 00005" for the first
# size, "00001 00003 00005" for the others). SDIR keeps the generated scenes (reused when present).
# CALLGRIND=0 skips the instruction counts (valgrind --tool=callgrind, 1 thread, one frame of the first
# size). Needs BIN (default build/bin/drench).
# Cost per particle is given twice: from processor time (`cpu_seconds`, std::clock over the call, with
# OMP_WAIT_POLICY=passive so that waiting threads do not spin), which a busy machine hardly changes, and
# from wall-clock time x threads, which it does.
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bin=${BIN:-build/bin/drench}
reps=${REPS:-3}
threads=${THREADS:-$(nproc)}
counts=${PARTICLES:-15000 60000 240000}
callgrind=${CALLGRIND:-1}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
work=${SDIR:-$tmp}
export OMP_WAIT_POLICY=passive
mkdir -p bench/results
out=bench/results/surface.md

# reconstruct N FRAME THREADS OPTIONS... -> "cpu_seconds triangles intersections particles seconds"
reconstruct() {
  local n=$1 f=$2 t=$3
  shift 3
  OMP_NUM_THREADS=$t "$bin" reconstruct "$work/$n/frames/water_$f.vtk" -o "$tmp/s.obj" -r 0.0025 -c 1.6 -l 2 \
    --cloth "$work/$n/frames/cloth_$f.obj" "$@" --json |
    python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["cpu_seconds"], d["triangles"], d["intersections"], d["particles"], d["seconds"])'
}
best() {  # N FRAME THREADS OPTIONS... -> the fastest of REPS runs
  local b="" line
  for _ in $(seq "$reps"); do
    line=$(reconstruct "$@")
    if [ -z "$b" ] || python3 -c "import sys; sys.exit(0 if float('${line%% *}') < float('${b%% *}') else 1)"; then b=$line; fi
  done
  echo "$b"
}
first=$(echo "$counts" | cut -d' ' -f1)
frames_of() {
  if [ -n "${FRAMES:-}" ]; then echo "$FRAMES"
  elif [ "$1" = "$first" ]; then echo 00000 00001 00002 00003 00004 00005
  else echo 00001 00003 00005; fi
}

for n in $counts; do
  [ -f "$work/$n/frames/water_00005.vtk" ] ||
    "$bin" bench-coupling --particles "$n" --faces 6300 --windows 200 --frame-every 40 --out "$work/$n" > /dev/null
done

{
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); OMP_NUM_THREADS=$threads; fastest of $reps runs; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)."
  echo "Scene: \`drench bench-coupling --particles N --faces 6300 --windows 200 --frame-every 40\` (particles raining onto a sagging sheet, h = 0.001). Reconstruction: r = 0.0025, cell 0.004 (-c 1.6), support 0.01 (-l 2), δ = half a cell. Times are of \`reconstruct\` alone (no file I/O, no intersection count)."
  echo
  echo "core·µs/particle from processor time (wall-clock × threads in brackets), dense → sparse. Same surface: the sparse path's triangle count equals the dense one's (tests/unit/test_surface_sparse.cpp checks that the triangles are the same)."
  echo
  echo "| particles | frame | cloth faces | triangles plain / aware | plain dense → sparse | aware dense → sparse | aware / plain, sparse | same surface plain / aware | intersections plain / aware dense / aware sparse |"
  echo "|---|---|---|---|---|---|---|---|---|"
  for n in $counts; do
    for f in $(frames_of "$n"); do
      read -r cdp ndp _ k wdp < <(best "$n" "$f" "$threads" --no-contact --dense)
      read -r csp nsp ip _ wsp < <(best "$n" "$f" "$threads" --no-contact)
      read -r cda nda ida _ wda < <(best "$n" "$f" "$threads" --dense)
      read -r csa nsa isa _ wsa < <(best "$n" "$f" "$threads")
      faces=$(grep -c '^f ' "$work/$n/frames/cloth_$f.obj")
      python3 - "$n" "$f" "$faces" "$k" "$threads" "$cdp $csp $cda $csa" "$wdp $wsp $wda $wsa" "$ndp $nsp $nda $nsa" "$ip $ida $isa" <<'PY'
import sys
n, f, faces, k, th, cpu, wall, tri, inter = sys.argv[1:]
k, th = int(k), int(th)
cdp, csp, cda, csa = map(float, cpu.split())
wdp, wsp, wda, wsa = map(float, wall.split())
ndp, nsp, nda, nsa = tri.split()
ip, ida, isa = inter.split()
us = lambda c, w: f"{c / k * 1e6:.2f} ({w * th / k * 1e6:.1f})" if k else "-"
same = lambda a, b: "yes" if a == b else f"no ({a} / {b})"
print(f"| {n} | {f} | {faces} | {nsp} / {nsa} | {us(cdp, wdp)} → {us(csp, wsp)} | {us(cda, wda)} → {us(csa, wsa)} | "
      f"{csa / csp:.2f} ({wsa / wsp:.2f}) | {same(ndp, nsp)} / {same(nda, nsa)} | {ip} / {ida} / {isa} |")
PY
    done
  done
  echo
  echo "Threads (sparse, frame 00003): wall-clock seconds at 1 and $threads threads, and the speed-up (a busy machine makes it smaller)."
  echo
  echo "| particles | plain 1 thread | plain $threads threads | speed-up | aware 1 thread | aware $threads threads | speed-up |"
  echo "|---|---|---|---|---|---|---|"
  for n in $counts; do
    read -r _ _ _ _ p1 < <(best "$n" 00003 1 --no-contact)
    read -r _ _ _ _ pn < <(best "$n" 00003 "$threads" --no-contact)
    read -r _ _ _ _ a1 < <(best "$n" 00003 1)
    read -r _ _ _ _ an < <(best "$n" 00003 "$threads")
    python3 -c "
p1, pn, a1, an = $p1, $pn, $a1, $an
print(f'| $n | {p1:.3f} | {pn:.3f} | {p1 / pn:.2f} | {a1:.3f} | {an:.3f} | {a1 / an:.2f} |')"
  done
  if [ "$callgrind" = 1 ] && command -v valgrind > /dev/null; then
    n=$(echo "$counts" | cut -d' ' -f1)
    f=00003
    echo
    echo "Instructions (valgrind --tool=callgrind, 1 thread, $n particles, frame $f; whole \`drench reconstruct\` process, file I/O and the intersection count included), per particle:"
    echo
    echo "| mode | dense | sparse | dense / sparse |"
    echo "|---|---|---|---|"
    for mode in plain aware; do
      opt=""
      [ "$mode" = plain ] && opt=--no-contact
      ir=()
      for path in --dense ""; do
        OMP_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" "$bin" reconstruct \
          "$work/$n/frames/water_$f.vtk" -o "$tmp/s.obj" -r 0.0025 -c 1.6 -l 2 \
          --cloth "$work/$n/frames/cloth_$f.obj" $opt $path --json > /dev/null 2>&1
        ir+=("$(callgrind_annotate "$work/cg.out" 2> /dev/null | sed -n 's/^\([0-9,]*\) .*PROGRAM TOTALS.*/\1/p' | tr -d ,)")
      done
      python3 -c "
d, s, n = ${ir[0]}, ${ir[1]}, $n
print(f'| $mode | {d / n:,.0f} | {s / n:,.0f} | {d / s:.2f} |')"
    done
  fi
  echo
  echo "For scale: splashsurf quotes 13.35 M particles in 2.5 s on 14 cores, about 2.6 core·µs per particle."
} | tee_keeping_notes "$out"
