#!/usr/bin/env bash
# Runs the LoD chain of lodgraph's procedural tree with the ASWF CG config (ACEScg working space) and
# checks that the manifest states it. Usage: examples/ocio/run.sh [LODGRAPH] [OUTDIR]
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
LODGRAPH=${1:-build/lodgraph}
OUT=${2:-$(mktemp -d)/tree-acescg}
CONFIG="$HERE/../../../shared/ocio/cg-config-v1.0.0_aces-v1.3_ocio-v2.1.ocio"
[ -f "$CONFIG" ] || { echo "missing $CONFIG (../shared not beside the checkout)" >&2; exit 2; }
"$LODGRAPH" lod -o "$OUT" --levels 3 --voxels 64 --set ocio_config="$CONFIG" -q
cs=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['color_space'])" "$OUT/manifest.json")
echo "working colour space: $cs (outputs in $OUT)"
[ "$cs" = "ACEScg" ]
