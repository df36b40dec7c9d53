// MeshInfo: counts, area, bounds and per-material face counts of a mesh, as a Table.
#pragma once
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeMeshInfoNodeType();
// The statistics MeshInfo reports (also used by exports and the LoD manifest).
nlohmann::json meshInfo(const Mesh& m);
}  // namespace lodgraph
