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
# OMP_NUM_THREADS; the scaling table also runs 1 thread. CALLGRIND=0 skips the instruction counts
# (valgrind --tool=callgrind, 1 thread, one 15K frame). Needs BIN (default build/bin/drench).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-build/bin/drench}
reps=${REPS:-3}
threads=${THREADS:-$(nproc)}
counts=${PARTICLES:-15000 60000 240000}
callgrind=${CALLGRIND:-1}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p bench/results
out=bench/results/surface.md

# reconstruct N FRAME THREADS OPTIONS... -> "seconds triangles intersections particles"
reconstruct() {
  local n=$1 f=$2 t=$3
  shift 3
  OMP_NUM_THREADS=$t "$bin" reconstruct "$work/$n/frames/water_$f.vtk" -o "$work/s.obj" -r 0.0025 -c 1.6 -l 2 \
    --cloth "$work/$n/frames/cloth_$f.obj" "$@" --json |
    python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["seconds"], d["triangles"], d["intersections"], d["particles"])'
}
best() {  # N FRAME THREADS OPTIONS... -> the fastest of REPS runs
  local b="" line
  for _ in $(seq "$reps"); do
    line=$(reconstruct "$@")
    if [ -z "$b" ] || python3 -c "import sys; sys.exit(0 if float('${line%% *}') < float('${b%% *}') else 1)"; then b=$line; fi
  done
  echo "$b"
}
frames_of() { ls "$work/$1/frames" | sed -n 's/^water_\([0-9]*\)\.vtk$/\1/p'; }

for n in $counts; do
  "$bin" bench-coupling --particles "$n" --faces 6300 --windows 200 --frame-every 40 --out "$work/$n" > /dev/null
done

{
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); OMP_NUM_THREADS=$threads; fastest of $reps runs; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)."
  echo "Scene: \`drench bench-coupling --particles N --faces 6300 --windows 200 --frame-every 40\` (particles raining onto a sagging sheet, h = 0.001). Reconstruction: r = 0.0025, cell 0.004 (-c 1.6), support 0.01 (-l 2), δ = half a cell. core·µs/particle = seconds × threads / particles, of \`reconstruct\` alone (no file I/O)."
  echo
  echo "| particles | frame | cloth faces | triangles plain / aware | core·µs/particle plain dense → sparse | core·µs/particle aware dense → sparse | aware / plain sparse | same surface plain / aware | intersections plain / aware dense / aware sparse |"
  echo "|---|---|---|---|---|---|---|---|---|"
  for n in $counts; do
    for f in $(frames_of "$n"); do
      read -r tdp ndp _ k < <(best "$n" "$f" "$threads" --no-contact --dense)
      read -r tsp nsp ip _ < <(best "$n" "$f" "$threads" --no-contact)
      read -r tda nda ida _ < <(best "$n" "$f" "$threads" --dense)
      read -r tsa nsa isa _ < <(best "$n" "$f" "$threads")
      faces=$(grep -c '^f ' "$work/$n/frames/cloth_$f.obj")
      python3 - "$n" "$f" "$faces" "$k" "$threads" "$tdp $tsp $tda $tsa" "$ndp $nsp $nda $nsa" "$ip $ida $isa" <<'PY'
import sys
n, f, faces, k, th, t, tri, inter = sys.argv[1:]
k, th = int(k), int(th)
tdp, tsp, tda, tsa = map(float, t.split())
ndp, nsp, nda, nsa = tri.split()
ip, ida, isa = inter.split()
us = lambda s: f"{s * th / k * 1e6:.2f}" if k else "-"
same = lambda a, b: "yes" if a == b else f"no ({a} / {b})"
print(f"| {n} | {f} | {faces} | {nsp} / {nsa} | {us(tdp)} → {us(tsp)} | {us(tda)} → {us(tsa)} | "
      f"{tsa / tsp:.2f} | {same(ndp, nsp)} / {same(nda, nsa)} | {ip} / {ida} / {isa} |")
PY
    done
  done
  echo
  echo "Threads (sparse, the middle frame of each size): core·µs/particle at 1 and $threads threads, and the speed-up."
  echo
  echo "| particles | frame | plain 1 thread | plain $threads threads | speed-up | aware 1 thread | aware $threads threads | speed-up |"
  echo "|---|---|---|---|---|---|---|---|"
  for n in $counts; do
    f=$(frames_of "$n" | sed -n 4p)
    read -r p1 _ _ k < <(best "$n" "$f" 1 --no-contact)
    read -r pn _ _ _ < <(best "$n" "$f" "$threads" --no-contact)
    read -r a1 _ _ _ < <(best "$n" "$f" 1)
    read -r an _ _ _ < <(best "$n" "$f" "$threads")
    python3 -c "
p1, pn, a1, an, k, th = $p1, $pn, $a1, $an, $k, $threads
us = lambda s, t: f'{s * t / k * 1e6:.2f}'
print(f'| $n | $f | {us(p1, 1)} | {us(pn, th)} | {p1 / pn:.2f} | {us(a1, 1)} | {us(an, th)} | {a1 / an:.2f} |')"
  done
  if [ "$callgrind" = 1 ] && command -v valgrind > /dev/null; then
    n=$(echo "$counts" | cut -d' ' -f1)
    f=$(frames_of "$n" | sed -n 4p)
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
          "$work/$n/frames/water_$f.vtk" -o "$work/s.obj" -r 0.0025 -c 1.6 -l 2 \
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
} | tee "$out"
