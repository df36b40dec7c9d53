// FilterFaces: the face subsets the LoD chain needs (paper Fig. 2 / Sec. 6.1): the macro-surface
// mesh that the next level analyses and simplifies, and the faces that leave the macro-surfaces
// at a level (voxelized from then on).
#include "mesh/FilterFaces.hpp"

#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/mesh.hpp"
#include "mesh/mesh_ops.hpp"

namespace lodgraph {

NodeType makeFilterFacesNodeType() {
  NodeType t;
  t.name = "FilterFaces";
  t.version = 1;
  t.category = "mesh";
  t.doc = "Keeps the macro-surface (flag 1) or sub-resolution (flag 0) faces of a mesh, with all per-face attributes "
          "and per-corner UVs. The flag comes from the optional 'flags' input (FaceData \"macro\" aligned with the "
          "mesh's faces, e.g. ClassifyMacroSurfaces.flags) or else from the mesh's own macro property.";
  t.inputs = {{"mesh", "Mesh", "mesh to filter"},
              {"flags", "FaceData", "per-face macro flag (1 macro, 0 sub-resolution); default: the mesh's macro property", true}};
  t.outputs = {{"mesh", "Mesh", "the kept faces (vertices renumbered in order of first use)"}};
  t.params = {enumParam("keep", "macro", {"macro", "sub_resolution"}, "which faces to keep")};
  t.compute = [](ComputeContext& c) {
    auto m = c.requireInput<Mesh>("mesh");
    auto flags = c.input<FaceData>("flags");
    if (flags && flags->faceCount() != m->faceCount())
      throw InputError("flags has " + std::to_string(flags->faceCount()) + " faces, the mesh " + std::to_string(m->faceCount()));
    bool macro = c.getString("keep") == "macro";
    auto out = std::make_shared<Mesh>(filterFaces(*m, [&](int f) {
      bool isMacro = flags ? flags->at(size_t(f)) != 0.f : m->macro[TriMesh::FaceHandle(f)] != 0;
      return isMacro == macro;
    }));
    c.output("mesh", std::shared_ptr<const Mesh>(out));
  };
  return t;
}

static const bool kRegistered = registerNode(makeFilterFacesNodeType());

}  // namespace lodgraph
