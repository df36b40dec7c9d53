// Mesh utilities shared by the LoD-chain nodes: face subsets and concatenation, preserving
// per-corner UVs and every per-face attribute.
#pragma once
#include <functional>

#include "lodgraph/data/mesh.hpp"

namespace lodgraph {

// A new mesh with the faces for which keep(face index) is true, in face order; vertices are
// renumbered in order of first use (deterministic). A face OpenMesh refuses (it would make an edge
// non-manifold) gets its own copies of its vertices, so no face is lost.
Mesh filterFaces(const Mesh& m, const std::function<bool(int)>& keep);
// a followed by b (b's material indices offset by a's material count). a is copied as it is (vertex,
// face and corner order, isolated vertices included) unless it has deleted elements (then its faces are
// re-added as filterFaces does); b's vertices follow a's, renumbered in order of first use.
Mesh mergeMeshes(const Mesh& a, const Mesh& b);

}  // namespace lodgraph
