#include "mesh/MergeMeshes.hpp"

#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/mesh.hpp"
#include "mesh/mesh_ops.hpp"

namespace lodgraph {

NodeType makeMergeMeshesNodeType() {
  NodeType t;
  t.name = "MergeMeshes";
  t.version = 2;  // 2: a copied as a whole (keeps its vertex order and isolated vertices)
  t.category = "mesh";
  t.doc = "Concatenates mesh a and mesh b (faces of a first; b's material indices offset by a's material count). "
          "a is copied as it is (vertex, face and corner order); b's vertices follow, numbered in order of first use. "
          "Per-face attributes, sources and UVs are kept.";
  t.inputs = {{"a", "Mesh", "first mesh"}, {"b", "Mesh", "second mesh"}};
  t.outputs = {{"mesh", "Mesh", "a followed by b"}};
  t.compute = [](ComputeContext& c) {
    auto a = c.requireInput<Mesh>("a");
    auto b = c.requireInput<Mesh>("b");
    c.output("mesh", std::make_shared<const Mesh>(mergeMeshes(*a, *b)));
  };
  return t;
}

NodeType makeEmptyMeshNodeType() {
  NodeType t;
  t.name = "EmptyMesh";
  t.version = 1;
  t.category = "mesh";
  t.doc = "An empty mesh (the start of an accumulation, e.g. the voxelized geometry before the first LoD).";
  t.outputs = {{"mesh", "Mesh", "a mesh without faces"}};
  t.compute = [](ComputeContext& c) { c.output("mesh", std::make_shared<const Mesh>()); };
  return t;
}

NodeType makeApplyCoverageNodeType() {
  NodeType t;
  t.name = "ApplyCoverage";
  t.version = 1;
  t.category = "mesh";
  t.doc = "Copies a per-face coverage (FaceData \"coverage\", e.g. BakeAttributes.coverage) onto a mesh's coverage "
          "property. Keeps geometry consumers (classification, collapses, ray casting) independent of colour: a "
          "colour-only texture edit leaves the coverage bytes, hence everything downstream of this node, cached.";
  t.inputs = {{"mesh", "Mesh", "geometry mesh"}, {"coverage", "FaceData", "per-face coverage aligned with the mesh's faces"}};
  t.outputs = {{"mesh", "Mesh", "the mesh with its coverage property set"}};
  t.compute = [](ComputeContext& c) {
    auto m = c.requireInput<Mesh>("mesh");
    auto cov = c.requireInput<FaceData>("coverage");
    if (cov->faceCount() != m->faceCount())
      throw InputError("coverage has " + std::to_string(cov->faceCount()) + " faces, the mesh " + std::to_string(m->faceCount()));
    auto out = std::make_shared<Mesh>(*m);
    for (auto f : out->om().faces()) out->coverage[f] = cov->at(size_t(f.idx()));
    c.output("mesh", std::shared_ptr<const Mesh>(out));
  };
  return t;
}

static const bool kRegistered = registerNode(makeMergeMeshesNodeType()) && registerNode(makeEmptyMeshNodeType()) &&
                                registerNode(makeApplyCoverageNodeType());

}  // namespace lodgraph
