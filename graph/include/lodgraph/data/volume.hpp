// The volume type: a set of named sparse OpenVDB grids sharing one transform (voxel size = r).
// Grids written by the voxelizer (paper Sec. 5): density (FloatGrid, fog volume), albedo,
// specular_albedo, sggx_diag (Sxx,Syy,Szz), sggx_offdiag (Sxy,Sxz,Syz) (Vec3SGrids).
#pragma once
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct Volume {
  openvdb::GridPtrVec grids;  // each grid named (grid->getName())
  nlohmann::json metadata = nlohmann::json::object();  // colour space, LoD index, resolution, ...

  openvdb::GridBase::ConstPtr find(const std::string& name) const;
  size_t voxelCount() const;  // active voxels of the "density" grid (or the first grid)
  size_t memoryBytes() const;
};

void serializeVolume(const Volume& v, ByteWriter& w);
std::shared_ptr<const Volume> deserializeVolume(ByteReader& r);
// Writes grids + metadata into a .vdb byte string (OpenVDB io::Stream format, loadable by vdb_print).
std::string volumeToVdbBytes(const Volume& v);

// Calls openvdb::initialize() once (thread-safe).
void ensureOpenVdbInitialized();

LODGRAPH_VALUE_TYPE(Volume, "Volume");

}  // namespace lodgraph
