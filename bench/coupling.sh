#!/usr/bin/env bash
# Coupling benchmark: bench-coupling over thickness, window length, slip and particle count, speed and
# error side by side, as one Markdown table on stdout (also written to bench/results/coupling.md).
#   bench/coupling.sh            the full matrix (h x dt x slip x {15K, 60K, 240K} particles)
#   bench/coupling.sh quick      15K particles only, plus 60K and 240K at the paper's h = dt = 0.001
# WINDOWS (default 100) sets windows per run. Needs build/bin/drench (./build.sh build).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin/drench
windows=${WINDOWS:-100}
mode=${1:-full}
mkdir -p bench/results
out=bench/results/coupling.md
{
  echo "Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); $windows windows per run, one core."
  echo
  echo "| particles | faces | h | dt | ccd | slip | ms/window median | p99 | broad | repulsion | ccd | friction | fail-safe | leaks | min d/h | momentum err | impacts | zones |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
  counts="15000 60000 240000"
  [ "$mode" = quick ] && counts="15000"
  for n in $counts; do
    for h in 0.0005 0.001 0.005; do
      for dt in 0.001 0.005 0.01; do
        for slip in free no-slip; do
          "$bin" bench-coupling --particles "$n" --thickness "$h" --dt "$dt" --slip "$slip" --windows "$windows" --row || true
        done
      done
    done
  done
  if [ "$mode" = quick ]; then
    for n in 60000 240000; do
      "$bin" bench-coupling --particles "$n" --windows "$windows" --row || true
    done
  fi
  # The paper's ccd modes at its own setting, and a cloth with mass (impulses move the cloth).
  "$bin" bench-coupling --ccd auto --windows "$windows" --row || true
  "$bin" bench-coupling --ccd off --windows "$windows" --row || true
  "$bin" bench-coupling --areal-density 0.1 --windows "$windows" --row || true
} | tee "$out"
