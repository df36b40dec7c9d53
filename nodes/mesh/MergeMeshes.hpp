// MergeMeshes: concatenates two meshes (the LoD chain's growing set of voxelized geometry).
#pragma once
#include "lodgraph/node.hpp"
namespace lodgraph {
NodeType makeMergeMeshesNodeType();
NodeType makeEmptyMeshNodeType();
NodeType makeApplyCoverageNodeType();
}
