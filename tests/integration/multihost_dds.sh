#!/usr/bin/env bash
# A drench session over DDS across three "hosts": drench-coupler, the fluid (drench-sph) and the cloth
# (drench-cloth) each in its own network namespace, joined by veth pairs to a bridge in a fourth namespace
# on 10.213.0.0/24, a subnet that exists only inside this test. Each process gets a Cyclone configuration
# made from examples/cyclonedds-multihost.xml.in that names only its namespace's eth0 and the other two
# hosts as unicast peers (no multicast).
#   1. tests/integration/multihost_scene.json over DDS on loopback, all three processes in one namespace
#      that has only lo (examples/cyclonedds-loopback.xml);
#   2. the same scene across the three namespaces: byte-identical frames, the same coupler figures;
#   3. a long run across them whose fluid link is cut (ip link set br-fluid down) mid-run: every process
#      ends within the liveliness lease + a margin, exit 3, naming the peer it lost.
# Afterwards no process runs in the namespaces and no namespace or segment of this run is left (a trap
# deletes them on every exit). Every wait has a deadline and a watchdog ends the test: it never hangs.
#   multihost_dds.sh BIN_DIR SOURCE_DIR
# Exit 0 passed, 1 failed, 77 skipped (namespaces not permitted here).
set -u
bin=${1:?usage: multihost_dds.sh BIN_DIR SOURCE_DIR}
src=${2:?usage: multihost_dds.sh BIN_DIR SOURCE_DIR}
# shellcheck source=multihost_net.sh
. "$src/tests/integration/multihost_net.sh"
mh_check

lease_ms=2000   # runtime.heartbeat_ms, the DDS liveliness lease of every writer (default 1 s: at a load of 11 on
                # 2 cores one session in about 40 saw a healthy peer's lease lapse)
margin_ms=3000  # beyond the lease: the detection slice, the goodbye to the others, a loaded machine (2.4 s seen)
# (the window timeout, 20 s, is far beyond the bound: only the lease can end the cut run in time)
scene=$src/tests/integration/multihost_scene.json
tag=drench-mh-$$
hosts=(coupler fluid cloth)
work=$(mktemp -d "${TMPDIR:-/tmp}/drench_multihost_XXXXXX")
status=0
watchdog=""
pid=() rc=() ended=()

cleanup() {
  local i
  # Only the processes not reaped yet: a reaped pid may belong to someone else by now.
  for i in "${!pid[@]}"; do [ -n "${rc[$i]:-}" ] || kill -KILL "${pid[$i]}" 2> /dev/null; done
  [ -z "$watchdog" ] || kill "$watchdog" 2> /dev/null
  mh_net_down "$tag" "${hosts[@]}"
  mh_ns_delete "$tag-lo"
}
trap cleanup EXIT
trap 'echo "multihost: interrupted"; exit 1' INT TERM HUP
(
  trap 'kill "$nap" 2> /dev/null; exit 0' TERM
  sleep 150 &
  nap=$!
  wait "$nap" && echo "multihost: watchdog: still running after 150 s, ending the test" && kill -TERM $$
) &
watchdog=$!

fail() {
  echo "FAIL: $*"
  status=1
}
now_ms() { echo $(($(date +%s%N) / 1000000)); }

if ! mh_net_up "$tag" "${hosts[@]}" || ! mh_loopback_up "$tag-lo"; then
  echo "FAIL: cannot set up the namespaces"
  exit 1
fi
for i in 1 2 3; do
  mh_dds_config "$src/examples/cyclonedds-multihost.xml.in" "$work/${hosts[$((i - 1))]}.xml" "$i" 3
done
echo "hosts: ${hosts[*]} = $(mh_addr 1) $(mh_addr 2) $(mh_addr 3) (namespaces $tag-*)"
ip -n "$tag-fluid" -brief addr

# The command of process i (0 coupler, 1 water, 2 cloth) of a session on URI writing to OUT, in argv[].
argv_of() {
  local i=$1 uri=$2 out=$3
  case $i in
    0) argv=("$bin/drench-coupler" "$scene" --uri "$uri" --summary "$out/coupler.json" --progress "$out/progress.json"
         --parent-pid $$ --heartbeat-ms "$lease_ms" --join-timeout-ms 20000 --window-timeout-ms 20000) ;;
    1) argv=("$bin/drench-sph" "$scene" --participant water --uri "$uri" --out "$out") ;;
    2) argv=("$bin/drench-cloth" "$scene" --participant cloth --uri "$uri" --out "$out") ;;
  esac
}

# start RUN MODE [--set ...]: the coupler, water and cloth of session RUN, all in namespace $tag-lo with the
# loopback configuration (MODE lo) or each in its own namespace with its own configuration (MODE hosts);
# output and logs in $work/RUN, pids in pid[].
start() {
  local run=$1 mode=$2 i ns config argv
  shift 2
  mkdir -p "$work/$run"
  pid=() rc=() ended=()
  for i in 0 1 2; do
    ns=$tag-${hosts[$i]} config=$work/${hosts[$i]}.xml
    [ "$mode" = lo ] && ns=$tag-lo config=$src/examples/cyclonedds-loopback.xml
    argv_of "$i" "dds://0/mh-$$-$run" "$work/$run"
    # The adapters take their deadlines from the environment, as under drench run.
    CYCLONEDDS_URI=file://$config OMP_NUM_THREADS=1 DRENCH_HEARTBEAT_MS=$lease_ms DRENCH_JOIN_TIMEOUT_MS=20000 \
      DRENCH_WINDOW_TIMEOUT_MS=20000 ip netns exec "$ns" "${argv[@]}" "$@" > "$work/$run/${hosts[$i]}.log" 2>&1 &
    pid[i]=$!
  done
}

# reap DEADLINE_MS: waits for the three processes until the clock reads DEADLINE_MS; 0 when all ended
# (exit codes in rc[], end times in ended[]), else kills and reaps the rest and returns 1.
reap() {
  local deadline=$1 i left
  while :; do
    left=0
    for i in 0 1 2; do
      [ -z "${rc[$i]:-}" ] || continue
      if kill -0 "${pid[$i]}" 2> /dev/null; then
        left=1
      else
        wait "${pid[$i]}"
        rc[i]=$? ended[i]=$(now_ms)
      fi
    done
    [ "$left" = 1 ] || return 0
    [ "$(now_ms)" -lt "$deadline" ] || break
    sleep 0.01
  done
  for i in 0 1 2; do
    [ -n "${rc[$i]:-}" ] && continue
    echo "still running at the deadline: ${hosts[$i]} (pid ${pid[$i]}), killed"
    kill -KILL "${pid[$i]}" 2> /dev/null
    wait "${pid[$i]}"
    rc[i]=killed
  done
  return 1
}

show_logs() {
  local h
  for h in "${hosts[@]}"; do
    echo "--- $1 $h.log"
    tail -n 5 "$work/$1/$h.log"
  done
}

# The figures of a coupler summary that depend on every window's data (not on timing).
figures() {
  grep -E '^ *"(contacts|impacts|candidate_pairs|leaks|min_distance_over_thickness|momentum_error|noslip_residual|particles_max|windows|exit_code)":' "$1"
}

# No process in the namespace NS (a check that counts: run 3 sees the fluid in its namespace first).
pids_in() { ip netns pids "$1" 2> /dev/null | tr '\n' ' '; }

# 1 + 2: the scene on loopback in one namespace, then across the three.
for run in lo hosts; do
  start "$run" "$run"
  if ! reap $(($(now_ms) + 60000)); then fail "$run: the session did not end within 60 s"; fi
  [ "${rc[*]}" = "0 0 0" ] || fail "$run: exit codes (coupler water cloth) ${rc[*]}, expected 0 0 0"
  [ "${rc[*]}" = "0 0 0" ] || show_logs "$run"
  echo "$run: exit codes ${rc[*]}; $(grep -h '"wall_seconds"' "$work/$run/coupler.json")"
done
compared=0
for f in "$work"/lo/frames/*; do
  g=$work/hosts/frames/$(basename "$f")
  if [ ! -f "$g" ]; then fail "hosts: no $(basename "$g")"; continue; fi
  cmp -s "$f" "$g" || fail "$(basename "$f") differs between loopback and three hosts"
  compared=$((compared + 1))
done
n_lo=$(find "$work/lo/frames" -type f | wc -l) n_hosts=$(find "$work/hosts/frames" -type f | wc -l)
# water 0..3 .vtk + .series, cloth 0..3 .vtk + .obj + .series
if [ "$compared" != 14 ] || [ "$n_hosts" != 14 ]; then
  fail "compared $compared frame files (loopback $n_lo, hosts $n_hosts), expected 14 each"
fi
# The comparison can see a difference: the water's first and last frames differ.
cmp -s "$work/hosts/frames/water_00000.vtk" "$work/hosts/frames/water_00003.vtk" &&
  fail "frames 0 and 3 of the water are the same: the comparison shows nothing"
figures "$work/lo/coupler.json" > "$work/lo/figures"
figures "$work/hosts/coupler.json" > "$work/hosts/figures"
cmp -s "$work/lo/figures" "$work/hosts/figures" || fail "the coupler's figures differ: $(diff "$work/lo/figures" "$work/hosts/figures")"
grep -Eq '"contacts": [1-9]' "$work/hosts/figures" || fail "no contact: the water never touched the cloth"
grep -q '"leaks": 0,' "$work/hosts/figures" || fail "leaks across three hosts"
echo "compared $compared frame files byte for byte; coupler figures: $(tr -d ' \n' < "$work/hosts/figures")"

# 3: a long run across the three hosts; the fluid's link cut once the session is past window 20.
start cut hosts --set time.end=20
deadline=$(($(now_ms) + 30000)) window=0
while [ "$window" -lt 20 ] && [ "$(now_ms)" -lt "$deadline" ]; do
  window=$(grep -o '"window": [0-9]*' "$work/cut/progress.json" 2> /dev/null | grep -o '[0-9]*$')
  window=${window:-0}
  kill -0 "${pid[0]}" "${pid[1]}" "${pid[2]}" 2> /dev/null || break
  sleep 0.02
done
[ "$window" -ge 20 ] || fail "cut: the session never reached window 20 (at $window)"
in_fluid=$(pids_in "$tag-fluid")
[ "$in_fluid" = "${pid[1]} " ] || fail "cut: the fluid's namespace runs '$in_fluid', expected pid ${pid[1]}"
t_cut=$(now_ms)
ip -n "$tag-br" link set br-fluid down
echo "cut: br-fluid down at window $window"
reap $((t_cut + lease_ms + margin_ms)) || fail "cut: not every process ended within the lease $lease_ms ms + $margin_ms ms"
for i in 0 1 2; do
  when="not by the deadline"
  [ -z "${ended[$i]:-}" ] || when="$((ended[i] - t_cut)) ms after the cut"
  echo "cut: ${hosts[$i]} exit ${rc[$i]}, $when: $(tail -n 1 "$work/cut/${hosts[$i]}.log")"
done
[ "${rc[*]}" = "3 3 3" ] || fail "cut: exit codes (coupler water cloth) ${rc[*]}, expected 3 3 3 (a peer failed)"
grep -q "participant 'water' died" "$work/cut/coupler.log" || fail "cut: the coupler does not name participant 'water'"
grep -q "drench-coupler died" "$work/cut/fluid.log" || fail "cut: the fluid does not name drench-coupler"
grep -q "participant 'water'" "$work/cut/cloth.log" || fail "cut: the cloth does not name participant 'water'"
last=$(grep -o '"window": [0-9]*' "$work/cut/progress.json" | grep -o '[0-9]*$')
[ "$last" -lt 10000 ] || fail "cut: the session ran to its end (window $last of 10000)"
[ "$status" = 0 ] || show_logs cut

# Nothing left: no process in the namespaces, no segment of these sessions, then no namespace.
for ns in "$tag-lo" "$tag-br" "${hosts[@]/#/$tag-}"; do
  [ -z "$(pids_in "$ns")" ] || fail "processes left in $ns: $(pids_in "$ns")"
done
for f in "/dev/shm/drench.mh-$$-"*; do [ ! -e "$f" ] || fail "segment left: $f"; done
cleanup
trap - EXIT
left=$(ip netns list | grep -c "^$tag-")
[ "$left" = 0 ] || fail "$left namespaces left: $(ip netns list | grep "^$tag-" | tr '\n' ' ')"
[ "$status" = 0 ] && rm -rf "$work" && echo "PASS" || echo "logs in $work"
exit "$status"
