#!/usr/bin/env bash
# lodgraph set-up on Debian 12 (as root): installs missing packages, configures, builds, then runs
# one job. Usage:
#   ./setup.sh demo [OUTDIR]   the main job: a 5-level hybrid LoD chain of lodgraph's built-in tree
#   ./setup.sh test            the whole test suite (CTest)
#   ./setup.sh bench           build and run every benchmark (tests/bench), prints one table
#   ./setup.sh build           set-up and build only
#   ./setup.sh sanitize        build ./build-asan (gcc, ASan + UBSan) and run the whole suite under it
#   ./setup.sh fuzz [SECONDS]  build the libFuzzer targets in ./build-fuzz (clang) and fuzz each one
#                              for SECONDS (default 600) on its corpus in tests/fuzz/corpus/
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
  libgtest-dev libgmock-dev libbenchmark-dev libmeshoptimizer-dev openimageio-tools libopenvdb-tools
  clang libclang-rt-14-dev"
# The suite's report tests load the HTML report in headless Chromium (tests/unit/test_eval_report.cpp).
case "$job" in test | sanitize) PKGS="$PKGS chromium" ;; esac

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
# libFuzzer targets (tests/fuzz/README.md): a clang build of their sources only in ./build-fuzz.
FUZZ_DIR=${FUZZ_BUILD_DIR:-$ROOT/build-fuzz}
FUZZ_TARGETS="fuzz_graph fuzz_obj fuzz_ply fuzz_cache_entry"
fuzz_build() {
  # fuzz_graph takes the node registry from the normal build's node library (tests/fuzz/CMakeLists.txt).
  cmake -S "$ROOT" -B "$FUZZ_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DLODGRAPH_FUZZ=ON \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DLODGRAPH_FUZZ_NODES_LIB="$BUILD_DIR/liblodgraph_nodes.so" >/dev/null
  cmake --build "$FUZZ_DIR" -j "$JOBS" --target $FUZZ_TARGETS
}
# fuzz_run SECONDS KEEP: each target for SECONDS, after replaying its committed corpus (seeds and
# regression inputs, tests/fuzz/corpus/<target>), with its dictionary; new inputs go to
# build-fuzz/corpus/<target> (KEEP=0: emptied first). Any crash fails the job; the
# reproducer is left in build-fuzz/artifacts/<target>/.
fuzz_run() {
  local secs=$1 keep=$2 t
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
  for t in $FUZZ_TARGETS; do
    local work="$FUZZ_DIR/corpus/$t" art="$FUZZ_DIR/artifacts/$t/"
    [ "$keep" = 1 ] || rm -rf "$work"
    mkdir -p "$work" "$art"
    local dict=() ; [ -f "$ROOT/tests/fuzz/$t.dict" ] && dict=(-dict="$ROOT/tests/fuzz/$t.dict")
    echo "fuzz: $t for ${secs}s" >&2
    "$FUZZ_DIR/$t" "$work" "$ROOT/tests/fuzz/corpus/$t" "${dict[@]}" -max_total_time="$secs" \
      -timeout=10 -rss_limit_mb=2048 -max_len=16384 -print_final_stats=1 -artifact_prefix="$art" 2>"$FUZZ_DIR/$t.log" \
      || { tail -n 60 "$FUZZ_DIR/$t.log" >&2; echo "fuzz: $t FAILED (reproducer in $art)" >&2; return 1; }
    grep -E "^(#[0-9]+ +DONE|stat::number_of_executed_units|stat::average_exec_per_sec)" "$FUZZ_DIR/$t.log" >&2 || true
  done
}

CMAKE_EXTRA=()
if [ "$job" = sanitize ]; then
  # ASan + UBSan build of everything (benchmarks left out); suppressions and their reasons live in
  # tests/sanitize/. halt_on_error: any UBSan report fails the test that triggered it.
  BUILD_DIR=${ASAN_BUILD_DIR:-$ROOT/build-asan}
  CMAKE_EXTRA=(-DLODGRAPH_SANITIZE=ON -DLODGRAPH_BUILD_BENCH=OFF)
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:verify_asan_link_order=0"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$ROOT/tests/sanitize/ubsan.supp"
  export LSAN_OPTIONS="suppressions=$ROOT/tests/sanitize/lsan.supp:print_suppressions=0"
fi
cmake -S "$ROOT" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${CMAKE_EXTRA[@]}" >/dev/null
if [ "$job" = fuzz ]; then
  cmake --build "$BUILD_DIR" -j "$JOBS" --target lodgraph_nodes  # fuzz_graph's node registry
else
  cmake --build "$BUILD_DIR" -j "$JOBS"
fi

case "$job" in
  build) ;;
  demo)
    out=${2:-$ROOT/out/demo}
    "$BUILD_DIR/lodgraph" lod -o "$out"
    ;;
  test)
    # The suite writes up to ~300 MB under $TMPDIR (meshes, caches, an install tree): say so up front when
    # a disk is nearly full, so that a failing write reads as what it is.
    for d in "$BUILD_DIR" "${TMPDIR:-/tmp}"; do
      free_mb=$(df -Pm "$d" | awk 'NR==2 {print $4}')
      [ "${free_mb:-0}" -ge 1024 ] || echo "setup: WARNING only ${free_mb} MB free on the disk of $d (tests need ~300 MB)" >&2
    done
    (cd "$BUILD_DIR" && ctest --output-on-failure -j "$JOBS" --timeout 1500)
    # Fuzz smoke (issue 9): every libFuzzer target replays its committed corpus, then fuzzes 10 s
    # (about 50 s in all),
    # when clang is installed; LODGRAPH_FUZZ_SMOKE=0 skips it.
    if [ "${LODGRAPH_FUZZ_SMOKE:-1}" != 0 ]; then
      if command -v clang++ >/dev/null; then
        fuzz_build
        fuzz_run 10 0
      else
        echo "setup: clang++ not installed: fuzz smoke SKIPPED" >&2
      fi
    fi
    ;;
  bench)
    cmake --build "$BUILD_DIR" --target bench
    ;;
  sanitize)
    cd "$BUILD_DIR"
    ctest --output-on-failure -j "$JOBS" --timeout 3000
    ;;
  fuzz)
    fuzz_build
    fuzz_run "${2:-600}" 1
    ;;
  *) echo "usage: $0 demo [OUTDIR] | test | bench | build | sanitize | fuzz [SECONDS]" >&2; exit 1 ;;
esac
