#!/bin/bash
# Issue #7 figures: cold run, unchanged re-run, re-run after a colour-texture edit, and a cold run with the
# edited texture (second cache); checks that the edit re-run's outputs equal the cold-edit outputs byte for byte.
# usage: tests/bench/edit_rerun.sh BUILD_DIR WORK_DIR [ASSET_DIR [MESH [TEXTURE]]]
#   defaults: ASSET_DIR=../bench_assets/oak_film (the ~280k-triangle eztree oak), MESH=oak_film.obj,
#   TEXTURE=oak_color_1k.jpg (the bark colour map). Each run: --levels 5 --voxels 256 -q under /usr/bin/time;
#   per-node / per-stage seconds are in WORK_DIR/{cold,same,edit}.run.json.
set -euo pipefail
B=$(realpath "$1"); W=$2
A=${3:-$(dirname "$0")/../../../bench_assets/oak_film}; M=${4:-oak_film.obj}; TEX=${5:-oak_color_1k.jpg}
rm -rf "$W"; mkdir -p "$W"; cp -r "$A" "$W/asset"
run() {  # run OUTDIR CACHE NAME
  /usr/bin/time -f "%e s wall, %U user + %S sys CPU-s, peak RSS %M KB" "$B/lodgraph" lod "$W/asset/$M" -o "$W/$1" \
    --cache "$W/$2" --levels 5 --voxels 256 -q 2> "$W/$3.time"
  cp "$W/$1/run.json" "$W/$3.run.json"
  echo "$3: $(tail -1 "$W/$3.time")"
}
run out cache cold
run out cache same
oiiotool "$W/asset/$TEX" --mulc 0.6,0.9,1.2 -o "$W/asset/$TEX"
run out cache edit
run coldedit cache2 coldedit
if diff -r -x run.json "$W/out" "$W/coldedit" >/dev/null; then echo "edit re-run == cold run with the edited texture";
else echo "DIFFER: edit re-run vs cold run with the edited texture"; diff -rq -x run.json "$W/out" "$W/coldedit" | head; exit 1; fi
