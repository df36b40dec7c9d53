// VoxelHits: the replay record of a voxelization (paper Sec. 5.2, Eq. 5.1).
//
// Per non-empty voxel: its integer coordinate, the number of rays cast, the number of rays that hit
// (Pocc = hits / rays) and a histogram of first-hit faces (face id -> number of rays whose first hit
// was that face, sorted by face id). From this record the voxel attributes (Pocc, mean albedo,
// mean specular albedo, mean SGGX with each hit weighted equally) are recomputed exactly from
// per-face attributes without casting rays again, so that a texture edit replays only the
// aggregation (issue 7).
//
// Layout is structure-of-arrays and compact: 12 bytes coordinate + 2 rays + 2 hits + 4 offset per
// voxel, 6 bytes per histogram entry (serialized with the face ids delta-coded as varints).
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct VoxelHits {
  // Grid: voxel index i covers [origin + i*voxelSize, origin + (i+1)*voxelSize).
  double voxelSize = 0;
  std::array<double, 3> origin{0, 0, 0};
  uint32_t raysPerVoxel = 0;
  uint64_t seed = 0;
  std::string sampling;      // "random", "naive", "stratified"
  uint64_t faceCount = 0;    // face count of the mesh the face ids refer to
  uint64_t raysCast = 0;     // total rays cast, including candidate voxels without any hit

  std::vector<std::array<int32_t, 3>> coords;  // sorted lexicographically (x, y, z)
  std::vector<uint16_t> rays;                  // rays cast for this voxel
  std::vector<uint16_t> hits;                  // rays that hit (Pocc numerator)
  std::vector<uint32_t> begin;                 // size voxels+1: histogram range of voxel v
  std::vector<uint32_t> faces;                 // histogram face ids (sorted within a voxel)
  std::vector<uint16_t> counts;                // histogram counts (sum = attribute sample size)

  size_t voxelCount() const { return coords.size(); }
  size_t memoryBytes() const {
    return coords.size() * 12 + rays.size() * 2 + hits.size() * 2 + begin.size() * 4 + faces.size() * 4 +
           counts.size() * 2 + 128;
  }
  // Throws std::runtime_error if the arrays are inconsistent.
  void validate() const;
};

void serializeVoxelHits(const VoxelHits& h, ByteWriter& w);
std::shared_ptr<const VoxelHits> deserializeVoxelHits(ByteReader& r);
// Registers the "VoxelHits" value type (idempotent).
void registerVoxelHitsType();

LODGRAPH_VALUE_TYPE(VoxelHits, "VoxelHits");

}  // namespace lodgraph
