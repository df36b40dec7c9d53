// VoxelAggregate node: per-voxel Pocc, mean attributes and microflake density from a VoxelHits
// record (paper Sec. 5.2, 5.4). Replays without ray casting after an attribute (texture) edit.
#pragma once
#include "lodgraph/node.hpp"
#include "voxel/density_fit.hpp"

namespace lodgraph {

NodeType makeVoxelAggregateNodeType();

// Voxels along the longest side of the mesh bounding box at voxel size r (metadata "resolution").
int voxelResolution(const Mesh& mesh, double r);

}  // namespace lodgraph
