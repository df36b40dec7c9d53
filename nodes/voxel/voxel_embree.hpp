// Embree 3 scene for the voxelizer (paper Sec. 5.2): opaque triangles in one geometry without a
// filter, partially covered triangles in a second geometry whose intersection/occlusion filters
// run the stochastic alpha test of voxelize.hpp. Exposed so benchmarks can trace the same scene.
#pragma once
#include <cstdint>
#include <vector>

#include <embree3/rtcore.h>

#include "voxel/ray_voxelizer.hpp"

namespace lodgraph::voxel {

// The context handed to rtcIntersect1/rtcOccluded1: the filter reads the voxel key from it and the
// ray index from ray.id.
struct AlphaContext {
  RTCIntersectContext base;
  uint64_t key = 0;
};

class VoxelScene {
 public:
  explicit VoxelScene(const TriangleSoup& soup);
  ~VoxelScene();
  VoxelScene(const VoxelScene&) = delete;
  VoxelScene& operator=(const VoxelScene&) = delete;

  RTCScene scene() const { return scene_; }
  uint32_t faceOf(unsigned geomID, unsigned primID) const {
    return geomID == opaqueGeom_ ? opaqueFace_[primID] : partialFace_[primID];
  }
  bool empty() const { return opaqueFace_.empty() && partialFace_.empty(); }

  // Public for the filter callback.
  std::vector<uint32_t> partialFace_;
  std::vector<float> partialCoverage_;

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  unsigned opaqueGeom_ = RTC_INVALID_GEOMETRY_ID, partialGeom_ = RTC_INVALID_GEOMETRY_ID;
  std::vector<uint32_t> opaqueFace_;
};

// The ray-casting part of voxelize() on a given scene and candidate list (sorted), for benchmarks.
VoxelHits castVoxels(const VoxelScene& scene, const TriangleSoup& soup, const std::vector<std::array<int32_t, 3>>& cand,
                     const VoxelizeParams& p, Interrupter& intr);

}  // namespace lodgraph::voxel
