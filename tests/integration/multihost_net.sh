# shellcheck shell=bash
# Sourced by tests/integration/multihost_dds.sh and bench/transport_veth.sh (bash): hosts as network
# namespaces on a private subnet that exists only while they do.
#   mh_check                      exit 77 (ctest: skipped) with the reason where namespaces cannot be made
#   mh_net_up PREFIX HOST...      namespace PREFIX-br holds bridge br0; each HOST gets namespace PREFIX-HOST
#                                 whose only interfaces are lo and eth0 = 10.213.0.N/24 (N = its place, from
#                                 1), joined to br0 by a veth pair whose bridge end is br-HOST
#   mh_net_down PREFIX HOST...    kills what still runs in them and deletes the namespaces (and so the veths)
#   mh_loopback_up NS             a namespace with lo only (up)
#   mh_addr N                     the address of host N
#   mh_dds_config TEMPLATE OUT N COUNT  writes the Cyclone configuration of host N of COUNT hosts: eth0 only,
#                                 no multicast, the other hosts as unicast peers
MH_SUBNET=10.213.0

mh_check() {
  command -v ip > /dev/null 2>&1 || { echo "skipped: ip (iproute2) missing"; exit 77; }
  local probe="drench-probe-$$"
  if ! ip netns add "$probe" 2> /dev/null; then
    echo "skipped: ip netns add is not permitted here (needs root or CAP_SYS_ADMIN)"
    exit 77
  fi
  if ! ip -n "$probe" link add probe0 type veth peer name probe1 2> /dev/null ||
    ! ip -n "$probe" link add probebr type bridge 2> /dev/null; then
    ip netns del "$probe"
    echo "skipped: veth pairs or bridges cannot be made in a network namespace here"
    exit 77
  fi
  ip netns del "$probe"
}

mh_addr() { echo "$MH_SUBNET.$1"; }

mh_net_up() {
  local prefix=$1 n=0 h
  shift
  ip netns add "$prefix-br" || return 1
  ip -n "$prefix-br" link add br0 type bridge || return 1
  ip -n "$prefix-br" link set br0 up || return 1
  for h in "$@"; do
    n=$((n + 1))
    ip netns add "$prefix-$h" || return 1
    ip -n "$prefix-br" link add "br-$h" type veth peer name eth0 netns "$prefix-$h" || return 1
    ip -n "$prefix-br" link set "br-$h" master br0 up || return 1
    ip -n "$prefix-$h" addr add "$(mh_addr $n)/24" dev eth0 || return 1
    ip -n "$prefix-$h" link set eth0 up || return 1
    ip -n "$prefix-$h" link set lo up || return 1
  done
}

mh_loopback_up() { ip netns add "$1" && ip -n "$1" link set lo up; }

# Kills whatever still runs in the namespace (only this run's processes can be in it), then deletes it.
mh_ns_delete() {
  local pids
  ip netns list | grep -q "^$1\( \|$\)" || return 0
  pids=$(ip netns pids "$1" 2> /dev/null)
  # shellcheck disable=SC2086
  [ -z "$pids" ] || kill -KILL $pids 2> /dev/null
  ip netns del "$1"
}

mh_net_down() {
  local prefix=$1 h
  shift
  for h in "$@"; do mh_ns_delete "$prefix-$h"; done
  mh_ns_delete "$prefix-br"
}

mh_dds_config() {
  local template=$1 out=$2 me=$3 count=$4 peers="" i
  for i in $(seq 1 "$count"); do
    [ "$i" = "$me" ] || peers="$peers<Peer Address=\"$(mh_addr "$i")\"/>"
  done
  sed -e 's/@INTERFACE@/eth0/' -e 's/@MULTICAST@/false/' -e "s|@PEERS@|$peers|" "$template" > "$out"
}
