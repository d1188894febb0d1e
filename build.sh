#!/usr/bin/env bash
# drench set-up: installs missing Debian packages, builds Release, then runs the demo or the test suite.
#   ./build.sh demo   build, then run the default example and print its summary
#   ./build.sh test   build, then run the whole test suite through ctest
#   ./build.sh build  build only
set -euo pipefail
cd "$(dirname "$0")"
mode=${1:-build}
case "$mode" in demo|test|build) ;; *) echo "usage: ./build.sh demo|test|build" >&2; exit 2 ;; esac

packages=(build-essential cmake ninja-build pkg-config libeigen3-dev libboost-dev cyclonedds-dev
          cyclonedds-tools libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev libcli11-dev
          libomp-dev libpng-dev iproute2 python3-numpy python3-vtk9 python3-meshio)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    echo "drench: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
  else
    echo "drench: missing packages; run as root:" >&2
    echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
fi

preset=release
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
cmake --preset "$preset" -DDRENCH_WERROR="$werror" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"

case "$mode" in
  demo)
    out=out/demo
    # The paper's Figure 3 scene (a jet onto a cloth pinned at its corners), shortened so that it ends
    # within about two minutes on two cores; drop the --set to run all 0.5 s.
    echo "drench demo: drench run examples/jet_on_cloth.json on shared memory -> $out"
    build/bin/drench run examples/jet_on_cloth.json --transport shm --out "$out" ${DRENCH_DEMO_SET:---set time.end=0.25}
    build/bin/drench render "$out" -o "$out/last_frame.png"
    echo
    echo "summary: $out/summary.json"
    echo "picture: $out/last_frame.png"
    echo "frames:  $out/frames/ (ParaView: open water.vtk.series and cloth.vtk.series)"
    ;;
  test)
    ctest --test-dir build --output-on-failure -j "$(nproc)" --timeout 600
    ;;
esac
