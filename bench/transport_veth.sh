#!/usr/bin/env bash
# Transport over a veth link beside loopback (docs/multi-host.md): the time per coupling window of drench
# sessions over DDS whose processes run in separate network namespaces joined by veth pairs to a bridge
# (tests/integration/multihost_net.sh; 10.213.0.0/24 exists only while this runs), against the same
# sessions with every process in one namespace that has only lo; beside Cyclone's ddsperf ping-pong at
# the same payloads over both. Needs root (ip netns). Prints a markdown section; with WRITE=1 it also
# replaces the section "Over a veth link" at the end of bench/results/transport.md.
#   bench/transport_veth.sh                          1K, 15K, 100K points
#   PARTICLES="1000 15000" bench/transport_veth.sh   a subset
# Rows:
#   fluid N    drench-coupler + one scripted fluid participant (build/bin/drench-test-participant) of N
#              points: per window the coupler announces, the participant publishes x0, x1, inverse masses
#              (7 doubles a point), the coupler gathers and scatters (no other body: no corrections);
#              veth: coupler and participant in two namespaces.
#   scene      tests/integration/multihost_scene.json (256 particles, 10x10 cloth) for 1000 windows:
#              drench-coupler, drench-sph and drench-cloth; veth: three namespaces.
# Window time = (the coupler's "done" line - its "all participants joined" line) / windows, so discovery
# and join are not in it; --no-verify; the median of REPS (default 5) sessions, shm, lo and veth taking
# turns (shm: the same session over shm://, the floor of what the processes cost besides DDS).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BUILD:-build}/bin
particles=${PARTICLES:-1000 15000 100000}
# shellcheck source=../tests/integration/multihost_net.sh
. tests/integration/multihost_net.sh
for b in drench-coupler drench-test-participant drench-sph drench-cloth; do
  [ -x "$bin/$b" ] || { echo "transport_veth.sh: $bin/$b not found (cmake --build ${BUILD:-build})" >&2; exit 2; }
done
command -v ddsperf > /dev/null || { echo "transport_veth.sh: ddsperf not found (apt-get install cyclonedds-tools)" >&2; exit 2; }
(mh_check > /dev/null) || { echo "transport_veth.sh: $(mh_check)" >&2; exit 2; }

tag=drench-tv-$$
tmp=$(mktemp -d)
cleanup() {
  mh_net_down "$tag" coupler fluid cloth
  mh_ns_delete "$tag-lo"
  rm -rf "$tmp"
}
trap cleanup EXIT
mh_net_up "$tag" coupler fluid cloth
mh_loopback_up "$tag-lo"
for i in 1 2 3; do
  mh_dds_config examples/cyclonedds-multihost.xml.in "$tmp/host$i.xml" "$i" 3
done
loopback=$PWD/examples/cyclonedds-loopback.xml
scene=$PWD/tests/integration/multihost_scene.json

# Runs command "$@" in namespace $1 with configuration $2; its output, each line prefixed with the time
# in ns, goes to $3 (in the background).
in_ns() {
  local ns=$1 config=$2 log=$3
  shift 3
  CYCLONEDDS_URI=file://$config OMP_NUM_THREADS=1 DRENCH_JOIN_TIMEOUT_MS=30000 DRENCH_WINDOW_TIMEOUT_MS=60000 \
    ip netns exec "$ns" "$@" 2>&1 | while IFS= read -r line; do echo "$(date +%s%N) $line"; done > "$log" &
}

# µs per window from a timestamped coupler log of W windows ("-" when it did not finish).
per_window() {
  local joined finished
  joined=$(grep -m1 'all participants joined' "$1" | cut -d' ' -f1)
  finished=$(grep -m1 'drench-coupler: done' "$1" | cut -d' ' -f1)
  if [ -z "$joined" ] || [ -z "$finished" ]; then
    echo "-"
    return
  fi
  awk -v a="$joined" -v b="$finished" -v w="$2" 'BEGIN { printf "%.1f", (b - a) / 1000 / w }'
}

# A scene for the scripted fluid: one sph participant "water" of W windows.
fluid_scene() {
  printf '{"name": "tv", "time": {"dt": 0.001, "end": %s}, "participants": [{"name": "water", "solver": "sph",
    "blocks": [{"min": [0, 0, 0], "max": [0.01, 0.01, 0.01]}]}]}\n' "$(awk -v w="$1" 'BEGIN { print w / 1000 }')" > "$2"
}

# fluid_window N W MODE: µs per window of the scripted fluid of N points over W windows (MODE shm, lo or
# veth; shm: shm:// in the lo namespace, the floor of what the processes do besides DDS).
fluid_window() {
  local n=$1 w=$2 mode=$3 uri=dds://0/tv-$$-$1-$3 c_ns=$tag-lo f_ns=$tag-lo c_cfg=$loopback f_cfg=$loopback
  [ "$mode" = veth ] && c_ns=$tag-coupler f_ns=$tag-fluid c_cfg=$tmp/host1.xml f_cfg=$tmp/host2.xml
  [ "$mode" = shm ] && uri=shm://tv-$$-$1
  fluid_scene "$w" "$tmp/fluid.json"
  in_ns "$c_ns" "$c_cfg" "$tmp/c.$n.$mode.log" "$bin/drench-coupler" "$tmp/fluid.json" --uri "$uri" --no-verify
  in_ns "$f_ns" "$f_cfg" "$tmp/f.$n.$mode.log" "$bin/drench-test-participant" --name water --uri "$uri" --points "$n"
  wait
  per_window "$tmp/c.$n.$mode.log" "$w"
}

scene_window() {
  local mode=$1 uri=dds://0/tv-$$-scene-$1 i cfg ns out=$tmp/scene.$1 cmd
  [ "$mode" = shm ] && uri=shm://tv-$$-scene
  mkdir -p "$out"
  for i in 1 2 3; do
    ns=$tag-lo cfg=$loopback
    [ "$mode" = veth ] && ns=$tag-$(echo coupler fluid cloth | cut -d' ' -f"$i") cfg=$tmp/host$i.xml
    case $i in
      1) cmd=("$bin/drench-coupler" "$scene" --uri "$uri" --no-verify) ;;
      2) cmd=("$bin/drench-sph" "$scene" --participant water --uri "$uri" --out "$out") ;;
      3) cmd=("$bin/drench-cloth" "$scene" --participant cloth --uri "$uri" --out "$out") ;;
    esac
    in_ns "$ns" "$cfg" "$out/$i.log" "${cmd[@]}" --set time.end=2
  done
  wait
  per_window "$out/1.log" 1000
}

# ddsperf round trip (µs, the median of its per-second medians after the first second, x2) at $1 bytes
# for 5 s: pong in namespace $2, ping in $3 with configurations $4, $5.
ddsperf_rtt() {
  local size=$1
  CYCLONEDDS_URI=file://$4 ip netns exec "$2" ddsperf -D 15 pong > "$tmp/pong.log" 2>&1 &
  local pong=$!
  sleep 1
  CYCLONEDDS_URI=file://$5 timeout 30 ip netns exec "$3" ddsperf -D 6 ping size "$size" > "$tmp/ping.log" 2>&1 || true
  kill "$pong" 2> /dev/null || true
  wait "$pong" 2> /dev/null || true
  grep -E " size $size .* 50% " "$tmp/ping.log" | sed 's/.* 50% \([0-9.]*\)us.*/\1/' | tail -n +2 | sort -g |
    awk '{ v[NR] = $1 } END { if (NR == 0) print "-"; else printf "%.1f", 2 * (NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2) }'
}

# The median of the numbers given ("-" among them: "-").
median() {
  printf '%s\n' "$@" | sort -g | awk '/^-$/ { bad = 1 } { v[NR] = $1 }
    END { if (bad || NR == 0) print "-"; else printf "%.1f", NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}

# Each session REPS times, shm, lo and veth taking turns (the machine's load changes under a run): the median.
reps=${REPS:-5}
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
rows=$tmp/rows.md
: > "$rows"
for n in $particles; do
  w=500
  [ "$n" -ge 15000 ] && w=200
  [ "$n" -ge 100000 ] && w=40
  bytes=$((56 * n))
  shm=() lo=() veth=()
  for _ in $(seq "$reps"); do
    shm+=("$(fluid_window "$n" "$w" shm)")
    lo+=("$(fluid_window "$n" "$w" lo)")
    veth+=("$(fluid_window "$n" "$w" veth)")
  done
  p_lo=$(ddsperf_rtt "$bytes" "$tag-lo" "$tag-lo" "$loopback" "$loopback")
  p_veth=$(ddsperf_rtt "$bytes" "$tag-fluid" "$tag-coupler" "$tmp/host2.xml" "$tmp/host1.xml")
  echo "| fluid $n | $bytes | $w | $(median "${shm[@]}") | $(median "${lo[@]}") | $(median "${veth[@]}") | $p_lo | $p_veth |" >> "$rows"
done
shm=() lo=() veth=()
for _ in $(seq "$reps"); do
  shm+=("$(scene_window shm)")
  lo+=("$(scene_window lo)")
  veth+=("$(scene_window veth)")
done
echo "| scene | - | 1000 | $(median "${shm[@]}") | $(median "${lo[@]}") | $(median "${veth[@]}") | - | - |" >> "$rows"
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

section=$tmp/section.md
{
  echo "## Over a veth link (\`bench/transport_veth.sh\`)"
  echo
  echo "$(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'), load average $load_before before, $load_after after."
  echo "lo = every process in one network namespace that has only lo (examples/cyclonedds-loopback.xml);"
  echo "veth = each process in its own namespace, eth0 on a veth pair to a Linux bridge, unicast discovery"
  echo "(configurations from examples/cyclonedds-multihost.xml.in). fluid N = drench-coupler and one scripted"
  echo "fluid participant of N points (7 doubles a point each window, no corrections: there is no other body);"
  echo "scene = tests/integration/multihost_scene.json, coupler, drench-sph and drench-cloth, 1000 windows."
  echo "shm = the same session over shm:// (what the processes cost besides the network)."
  echo "Window = the coupler's time from \"all participants joined\" to \"done\" / windows (--no-verify),"
  echo "the median of $reps sessions each, shm, lo and veth taking turns."
  echo "ddsperf = \`ddsperf ping size B\` against \`ddsperf pong\`, round trip (2x its median half round trip)."
  echo
  echo "| session | state bytes | windows | window µs, shm | window µs, dds lo | window µs, dds veth | ddsperf RTT µs, lo | ddsperf RTT µs, veth |"
  echo "|---|---|---|---|---|---|---|---|"
  cat "$rows"
} > "$section"
cat "$section"
if [ "${WRITE:-0}" = 1 ]; then
  out=bench/results/transport.md
  before=$(awk '/^## Over a veth link/ { exit } { print }' "$out")  # without its trailing blank lines
  { printf '%s\n\n' "$before"; cat "$section"; } > "$out"
fi
