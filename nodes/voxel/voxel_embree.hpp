// Embree 3 scene for the voxelizer (paper Sec. 5.2): opaque triangles in one geometry without a
// filter, partially covered triangles in a second geometry whose intersection/occlusion filters
// run the stochastic alpha test of ray_voxelizer.hpp, texture-alpha triangles in a third one whose
// filters test the alpha map at the hit UV. Exposed so benchmarks can trace the same scene.
#pragma once
#include <cstdint>
#include <vector>

#include <embree3/rtcore.h>

#include "common/alpha_maps.hpp"
#include "voxel/ray_voxelizer.hpp"

namespace lodgraph::voxel {

// The context handed to rtcIntersect1/rtcOccluded1: the filter reads the voxel key from it and the
// ray index from ray.id.
struct AlphaContext {
  RTCIntersectContext base;
  uint64_t key = 0;
  alpha::PerThread* thr = nullptr;  // texture alpha: the calling thread's OIIO record
};

class VoxelScene {
 public:
  explicit VoxelScene(const TriangleSoup& soup);
  ~VoxelScene();
  VoxelScene(const VoxelScene&) = delete;
  VoxelScene& operator=(const VoxelScene&) = delete;

  RTCScene scene() const { return scene_; }
  uint32_t faceOf(unsigned geomID, unsigned primID) const {
    return geomID == opaqueGeom_ ? opaqueFace_[primID] : geomID == partialGeom_ ? partialFace_[primID] : texFace_[primID];
  }
  bool empty() const { return opaqueFace_.empty() && partialFace_.empty() && texFace_.empty(); }
  // True if some triangle is alpha-tested against a texture (the rays then need an OIIO per-thread record).
  bool textured() const { return !texFace_.empty(); }
  const alpha::AlphaMaps* alphaMaps() const { return alphaMaps_.get(); }

  // Public for the filter callbacks.
  std::vector<uint32_t> partialFace_;
  std::vector<float> partialCoverage_;
  std::vector<uint32_t> texFace_;
  std::vector<TexAlpha> texAlpha_;
  std::shared_ptr<const alpha::AlphaMaps> alphaMaps_;

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  unsigned opaqueGeom_ = RTC_INVALID_GEOMETRY_ID, partialGeom_ = RTC_INVALID_GEOMETRY_ID,
           texGeom_ = RTC_INVALID_GEOMETRY_ID;
  std::vector<uint32_t> opaqueFace_;
};

// The ray-casting part of voxelize() on a given scene and candidate list (sorted), for benchmarks.
VoxelHits castVoxels(const VoxelScene& scene, const TriangleSoup& soup, const std::vector<std::array<int32_t, 3>>& cand,
                     const VoxelizeParams& p, Interrupter& intr);

}  // namespace lodgraph::voxel
