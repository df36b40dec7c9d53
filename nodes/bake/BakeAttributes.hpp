// BakeAttributes node: per-triangle diffuse/specular albedo, SGGX and coverage from the mesh's
// textures (Loubet & Neyret 2017, Sec. 4.2). Algorithm: bake/bake.hpp.
#pragma once
#include "bake/bake.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {

Table bakeStatsTable(const bake::BakeResult& r, const color::ColorConfig& cfg);
NodeType makeBakeAttributesNodeType();

}  // namespace lodgraph
