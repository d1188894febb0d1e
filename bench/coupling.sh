#!/usr/bin/env bash
# Coupling benchmark: bench-coupling, speed and error side by side, as Markdown tables on stdout (also
# written to bench/results/coupling.md), in one run:
#   1. before and after: the previous coupler (bench-coupling --legacy: spatial hash rebuilt every window)
#      against the current one at the paper's setting (15K particles, 6,272 faces, h = dt = 0.001), on one
#      and two threads (OMP_NUM_THREADS);
#   2. scaling: 15K / 60K / 240K particles on 6K and 25K faces, one and two threads, with each median's
#      ratio to the 15K one of its faces and threads;
#   3. the matrix: thickness x window length x slip (at 15K, 60K and 240K particles; 15K only in quick mode),
#      the paper's ccd modes and a cloth with mass: every row must show 0 leaks.
#   bench/coupling.sh            everything
#   bench/coupling.sh quick      the matrix at 15K particles only
# WINDOWS (default 100) sets windows per run. Needs build/bin/drench (./build.sh build).
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/lib.sh
bin=build/bin/drench
windows=${WINDOWS:-100}
mode=${1:-full}
mkdir -p bench/results
out=bench/results/coupling.md
header() {
  echo "| coupler | threads | particles | faces | h | dt | ccd | slip | ms/window median | p99 | broad | repulsion | ccd | friction | fail-safe | leaks | min d/h | momentum err | impacts | zones |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
}
row() {  # row THREADS ARGS...: one bench-coupling row
  local threads=$1
  shift
  OMP_NUM_THREADS=$threads "$bin" bench-coupling --windows "$windows" --row "$@" || true
}
median() { awk -F'|' '{gsub(/ /, "", $10); print $10}'; }
{
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); load average $(cut -d' ' -f1-3 /proc/loadavg) at the start; $windows windows per run."
  echo
  echo "## Before and after, at the paper's setting"
  echo
  header
  for coupler in legacy new; do
    flag=""
    [ "$coupler" = legacy ] && flag=--legacy
    for threads in 1 2; do row "$threads" $flag; done
  done
  echo
  echo "## Scaling"
  echo
  header
  ratios=""
  for faces in 6300 25000; do
    for threads in 1 2; do
      base=""
      for n in 15000 60000 240000; do
        r=$(row "$threads" --particles "$n" --faces "$faces")
        echo "$r"
        m=$(echo "$r" | median)
        [ -z "$base" ] && base=$m
        ratios+="$faces faces, $threads threads, $n particles: $(awk -v a="$m" -v b="$base" 'BEGIN { printf "%.2f", a / b }') x the 15K median"$'\n'
      done
    done
  done
  echo
  echo "$ratios" | sed '/^$/d; s/^/- /'
  echo
  echo "## Matrix (one thread)"
  echo
  header
  counts="15000 60000 240000"
  [ "$mode" = quick ] && counts="15000"
  for n in $counts; do
    for h in 0.0005 0.001 0.005; do
      for dt in 0.001 0.005 0.01; do
        for slip in free no-slip; do
          row 1 --particles "$n" --thickness "$h" --dt "$dt" --slip "$slip"
        done
      done
    done
  done
  # The paper's ccd modes at its own setting, and a cloth with mass (impulses move the cloth), before and after.
  row 1 --ccd auto
  row 1 --ccd off
  row 1 --areal-density 0.1
  row 1 --areal-density 0.1 --legacy
} | tee_keeping_notes "$out"
