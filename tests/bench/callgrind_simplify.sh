#!/bin/sh
# Instruction and simulated cache-miss counts of Simplifier::run (set-up + collapse loop) for one all-macro
# Simplify: deterministic, so two builds compare exactly where timings on a shared machine do not.
# Usage: tests/bench/callgrind_simplify.sh BUILD_DIR MESH REL PLACEMENT(0 volume, 1 qem)
#   e.g. tests/bench/callgrind_simplify.sh build ../shared/assets/spot/spot_triangulated.obj 0.03 0
# Prints: Ir (instructions), Dr, Dw, I1mr, D1mr, D1mw, ILmr, DLmr, DLmw (callgrind's events; D1 48 KiB,
# last level 2 MiB, the per-core L2 of the machine the figures in the issue notes come from).
set -eu
[ $# -eq 4 ] || { echo "usage: $0 BUILD_DIR MESH REL PLACEMENT" >&2; exit 2; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect='*Simplifier::run*' --cache-sim=yes \
  --D1=49152,12,64 --LL=2097152,16,64 "$1/tests/bench/lodgraph_simplify_once" "$2" "$3" "$4" 2>/dev/null
callgrind_annotate "$out" 2>/dev/null | grep -m1 'PROGRAM TOTALS' | sed 's/([0-9.]*%)//g'
