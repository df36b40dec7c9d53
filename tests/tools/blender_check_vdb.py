# Blender load check of a lodgraph .vdb (issue 6: "the file must load in Blender 3.4 as density and
# colour attributes"). Run in background mode:
#
#   blender -b --factory-startup --python-exit-code 1 --python tests/tools/blender_check_vdb.py -- FILE.vdb
#
# Imports FILE.vdb as a Volume object and asserts that the grids `density` (float), `color` and
# `albedo` (3-float vectors) load, and that the evaluated volume has a non-empty bounding box
# (i.e. Blender found active voxels). Any failure raises, so Blender exits with code 1.
import sys

import bpy


def fail(msg):
    raise RuntimeError("blender_check_vdb: " + msg)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 1:
        fail("usage: blender -b --python blender_check_vdb.py -- FILE.vdb")
    path = argv[0]

    vol = bpy.data.volumes.new("lodgraph_check")
    vol.filepath = path
    obj = bpy.data.objects.new("lodgraph_check", vol)
    bpy.context.scene.collection.objects.link(obj)

    grids = vol.grids
    if not grids.load():
        fail("%s: cannot load grids: %s" % (path, grids.error_message))
    if grids.error_message:
        fail("%s: %s" % (path, grids.error_message))
    # Blender's names for OpenVDB grid types: FloatGrid -> FLOAT, Vec3SGrid -> VECTOR_FLOAT.
    expected = {"density": "FLOAT", "color": "VECTOR_FLOAT", "albedo": "VECTOR_FLOAT"}
    found = {g.name: g for g in grids}
    print("blender_check_vdb: %s: %d grids: %s" % (
        path, len(grids), ", ".join("%s(%s, %d ch)" % (g.name, g.data_type, g.channels) for g in grids)))
    for name, dtype in expected.items():
        g = found.get(name)
        if g is None:
            fail("%s: grid '%s' missing (have %s)" % (path, name, sorted(found)))
        if not g.load() or not g.is_loaded:
            fail("%s: grid '%s' does not load" % (path, name))
        if g.data_type != dtype:
            fail("%s: grid '%s' has type %s, expected %s" % (path, name, g.data_type, dtype))
        if g.channels != (1 if dtype == "FLOAT" else 3):
            fail("%s: grid '%s' has %d channels" % (path, name, g.channels))

    # Bounding box of the evaluated volume (Blender computes it from the grids' active voxels).
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    bb = [tuple(c) for c in ev.bound_box]
    lo = [min(c[i] for c in bb) for i in range(3)]
    hi = [max(c[i] for c in bb) for i in range(3)]
    ext = [hi[i] - lo[i] for i in range(3)]
    print("blender_check_vdb: bounds min (%.4g, %.4g, %.4g) max (%.4g, %.4g, %.4g)" % (*lo, *hi))
    if not all(e > 0 for e in ext):
        fail("%s: empty active-voxel bounding box %s .. %s" % (path, lo, hi))
    print("blender_check_vdb: OK")


main()
