#!/usr/bin/env bash
# lodgraph set-up on Debian 12 (as root): installs missing packages, configures, builds, then runs
# one job. Usage:
#   ./setup.sh demo [OUTDIR]   the main job: a 5-level hybrid LoD chain of lodgraph's built-in tree
#   ./setup.sh test            the whole test suite (CTest)
#   ./setup.sh bench           build and run every benchmark (tests/bench), prints one table
#   ./setup.sh build           set-up and build only
# Environment: BUILD_DIR (default ./build), JOBS (default: nproc).
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build}
JOBS=${JOBS:-$(nproc)}
job=${1:-demo}

PKGS="build-essential cmake ninja-build pkg-config ccache git
  libopenmesh-dev libembree-dev libopenvdb-dev libboost-iostreams-dev libopenimageio-dev libopencolorio-dev
  nlohmann-json3-dev libtbb-dev libxxhash-dev libvalijson-dev libcli11-dev libtinygltf-dev
  libgtest-dev libgmock-dev libbenchmark-dev libmeshoptimizer-dev openimageio-tools libopenvdb-tools"

missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing$missing" >&2
  if [ "$(id -u)" != 0 ]; then echo "setup: missing packages and not root; install them:$missing" >&2; exit 1; fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

export CCACHE_DIR=${CCACHE_DIR:-$HOME/.cache/ccache}
# Paths relative to the checkout, so clones in other folders (CI) hit the same cache entries.
export CCACHE_BASEDIR="$ROOT" CCACHE_NOHASHDIR=true
cmake -S "$ROOT" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD_DIR" -j "$JOBS"

case "$job" in
  build) ;;
  demo)
    out=${2:-$ROOT/out/demo}
    "$BUILD_DIR/lodgraph" lod -o "$out"
    ;;
  test)
    cd "$BUILD_DIR"
    ctest --output-on-failure -j "$JOBS" --timeout 1500
    ;;
  bench)
    cmake --build "$BUILD_DIR" --target bench
    ;;
  *) echo "usage: $0 demo [OUTDIR] | test | bench | build" >&2; exit 1 ;;
esac
