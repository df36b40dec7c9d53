#!/bin/sh
# ctest wrapper for the Blender 3.4 load check (issue 6): builds a one-level LoD of lodgraph's
# built-in tree, then imports its .vdb in Blender (tests/tools/blender_check_vdb.py).
#   blender_check_vdb.sh BLENDER LODGRAPH_CLI WORK_DIR
set -eu
blender="$1"; cli="$2"; work="$3"
here="$(cd "$(dirname "$0")" && pwd)"
rm -rf "$work"
mkdir -p "$work"
"$cli" lod -o "$work/out" --levels 1 --voxels 32 --no-cache --threads 1 > "$work/lod.log" 2>&1 || { cat "$work/lod.log"; exit 1; }
vdb="$(ls "$work"/out/*.vdb | head -n 1)"
[ -f "$vdb" ] || { echo "no .vdb written in $work/out"; exit 1; }
exec "$blender" -b --factory-startup --python-exit-code 1 --python "$here/blender_check_vdb.py" -- "$vdb"
