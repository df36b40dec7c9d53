#!/usr/bin/env bash
# The cached re-run after a colour-only texture edit (issue 7): builds the LoD chain of lodgraph's
# procedural tree, re-runs it unchanged, recolours the bark texture (same alpha) and re-runs again.
# Only baking, the replayed pre-filtering, the voxel attribute aggregation and the exports recompute;
# classification, collapses and ray casting stay cached. Prints the wall time and what ran per run.
#
# Usage: examples/texture-edit/run.sh [LODGRAPH] [WORKDIR] [extra lodgraph lod args...]
#   LODGRAPH defaults to build/lodgraph, WORKDIR to a fresh temporary directory.
#   ASSET=path/to/asset.obj EDIT=texture.png: another asset instead (its folder is copied to WORKDIR/asset;
#   EDIT names the texture in that folder to recolour).
set -euo pipefail
LODGRAPH=${1:-build/lodgraph}
WORK=${2:-$(mktemp -d)}
shift $(( $# > 2 ? 2 : $# )) || true
OUT="$WORK/out"
CACHE="$WORK/cache"
rm -rf "$OUT" "$CACHE"

summary() {  # run.json -> wall time, computed/cached counts, cache size, the replay's and the costliest stages
  python3 - "$1" "$2" "$(du -sb "$CACHE" | cut -f1)" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
lod = j.get("lod", {})
comp = [n for n in j["nodes"] if n["status"] == "computed"]
stages = {}
for n in comp:
    stages[n["type"]] = stages.get(n["type"], 0.0) + n["seconds"]
top = ", ".join(f"{t} {s:.2f}s" for t, s in sorted(stages.items(), key=lambda x: -x[1])[:6])
print(f"{sys.argv[2]:<22} wall {lod.get('wall_seconds', 0):7.2f} s   computed {j['computed']:3d}  cached {j['cached']:3d}   "
      f"cache {int(sys.argv[3]) / 1e6:.0f} MB   PrefilterReplay {stages.get('PrefilterReplay', 0):.2f}s   {top}")
PY
}

HERE=$(cd "$(dirname "$0")" && pwd)
if [ -n "${ASSET:-}" ]; then
  # 0. the given asset's folder into $WORK/asset
  rm -rf "$WORK/asset" && mkdir -p "$WORK" && cp -r "$(dirname "$ASSET")" "$WORK/asset"
  OBJ="$WORK/asset/$(basename "$ASSET")"
  TEX="$WORK/asset/${EDIT:?EDIT names the texture to recolour}"
else
  # 0. lodgraph's procedural tree (the default asset of `lodgraph lod`) into $WORK/asset
  "$LODGRAPH" run "$HERE/../tree/generate.graph.json" --set out="$WORK/asset" -q
  OBJ="$WORK/asset/tree.obj"
  TEX="$WORK/asset/tree_bark.png"
fi
# 1. cold run
"$LODGRAPH" lod "$OBJ" -o "$OUT" --cache "$CACHE" -q "$@"
summary "$OUT/run.json" "cold"
# 2. nothing changed
"$LODGRAPH" lod "$OBJ" -o "$OUT" --cache "$CACHE" -q "$@"
summary "$OUT/run.json" "nothing changed"
# 3. colour-only edit of the bark texture (RGB scaled, no alpha channel touched), then re-run
oiiotool "$TEX" --mulc 0.5,0.8,1.3 -o "$TEX"
"$LODGRAPH" lod "$OBJ" -o "$OUT" --cache "$CACHE" -q "$@"
summary "$OUT/run.json" "after texture edit"
python3 - "$OUT/run.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print("recomputed:", " ".join(n["id"] for n in j["nodes"] if n["status"] == "computed"))
PY
echo "outputs: $OUT"
