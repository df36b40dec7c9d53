// Voxelize node: ray-cast voxelization of sub-resolution geometry (paper Sec. 5.2, 5.3, Algorithm 1).
// Outputs the VoxelHits replay record; VoxelAggregate turns it into the volume.
#pragma once
#include "common/alpha_maps.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/node.hpp"
#include "voxel/ray_voxelizer.hpp"

namespace lodgraph {

NodeType makeVoxelizeNodeType();

// Which faces of the mesh are voxelized.
enum class VoxelFaceSelection { All, SubResolution, Select };

// Builds the triangle soup of the selected faces (face ids = mesh face indices). coverage / select may
// be null (coverage then comes from the mesh's coverage property). With `maps` (the mesh's alpha maps,
// Voxelize alpha = "texture"), faces whose material has an alpha map are alpha-tested at the hit UV
// against it (times the material opacity; MASK materials against their cutoff) instead of using their
// coverage. Throws InputError on bad data.
voxel::TriangleSoup buildVoxelSoup(const Mesh& mesh, VoxelFaceSelection sel, const FaceData* coverage,
                                   const FaceData* select, std::shared_ptr<const alpha::AlphaMaps> maps = nullptr);

}  // namespace lodgraph
