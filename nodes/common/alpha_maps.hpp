// Alpha maps of a mesh's materials, looked up at a surface point's UV: the alpha test of the reference
// renders (Loubet & Neyret 2017, Sec. 6.3 / Fig. 12, nodes/render/render_core.cpp) and of the
// voxelizer's "texture" alpha mode (Sec. 5.2, nodes/voxel/ray_voxelizer.cpp) share this one lookup.
//
// Rules (those of BakeAttributes): the alpha of a material is channel 3 of a 4-channel map, 1 of a
// 2-channel map, else 0 (a 1- or 3-channel alpha map that is the material's diffuse map itself, as glTF MASK /
// BLEND materials name it, has no alpha: the material is opaque), read as data (no colour conversion) through one process-wide OIIO
// TextureSystem: bilinear, level 0 (no MIP), periodic wrap, t = 1 - v. The material's opacity
// multiplies it; the caller applies the MASK cutoff or the stochastic test.
#pragma once
#include <atomic>
#include <mutex>
#include <string>
#include <vector>

#include <OpenImageIO/texture.h>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph::alpha {

// The process-wide texture system for alpha maps (raw files; 512 MB tile cache; never destroyed).
OIIO::TextureSystem* textureSystem();
using PerThread = OIIO::TextureSystem::Perthread;
// The calling thread's OIIO per-thread record (call once per task, pass to lookup()).
inline PerThread* perThread() { return textureSystem()->get_perthread_info(); }

// The channel holding alpha in a map with `channels` channels: 3 of 4, 1 of 2, else 0.
inline int alphaChannel(int channels) { return channels == 4 ? 3 : channels == 2 ? 1 : 0; }

// Materials referenced by at least one face of m (face material in range).
std::vector<bool> usedMaterials(const Mesh& m);
// Alpha map files of the used materials (sorted, unique): the files an alpha test reads.
std::vector<std::string> alphaTextureFiles(const Mesh& m);

// XXH3-128 of the decoded alpha channel (level 0 of subimage 0: width, height, channel index and the
// channel's values as float), i.e. of exactly the data lookups read and nothing else: editing the colour
// channels of an RGBA map leaves it unchanged. Memoized per process by the file's content hash, so a file
// is decoded once while it does not change. Throws InputError naming the file if it cannot be read.
Hash128 alphaChannelHash(const std::string& path);

// The alpha maps of a mesh's used materials, opened for lookups.
class AlphaMaps {
 public:
  AlphaMaps() = default;
  // Opens the alpha map of every used material that has one (a file whose bytes changed since this process
  // last opened it is re-read). Throws InputError naming the file (missing or unreadable).
  explicit AlphaMaps(const Mesh& m);
  AlphaMaps(const AlphaMaps&) = delete;
  AlphaMaps& operator=(const AlphaMaps&) = delete;

  // Index of material mi's alpha map, -1 if it has none (or mi is out of range / unused).
  int mapOfMaterial(int mi) const { return mi >= 0 && size_t(mi) < matMap_.size() ? matMap_[mi] : -1; }
  size_t size() const { return maps_.size(); }
  const std::string& path(int k) const { return maps_[k].path; }

  // The map's alpha at texture coordinate (u, v) (bilinear; t = 1 - v). A failed lookup returns 1 and is
  // recorded (first error kept): check failed() after the parallel loop.
  float lookup(int k, float u, float v, PerThread* thr) const;
  bool failed() const { return failed_.load(std::memory_order_relaxed); }
  // The first lookup failure as "PATH: texture lookup failed: ..." (empty if none).
  std::string firstError() const;

 private:
  struct Map {
    OIIO::TextureSystem::TextureHandle* handle = nullptr;
    int channel = 0;
    bool hasAlphaChannel = false;  // 2 or >= 4 channels
    std::string path;
  };
  std::vector<Map> maps_;
  std::vector<int> matMap_;
  mutable std::atomic<bool> failed_{false};
  mutable std::mutex errMutex_;
  mutable std::string firstError_;
};

}  // namespace lodgraph::alpha
