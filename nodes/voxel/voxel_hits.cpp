// VoxelHits serialization (replay record of paper Sec. 5.2); see voxel_hits.hpp.
#include "voxel/voxel_hits.hpp"

#include <stdexcept>

namespace lodgraph {

namespace {
constexpr uint32_t kFormat = 1;

void putVarint(std::string& s, uint64_t v) {
  while (v >= 0x80) {
    s.push_back(char(uint8_t(v) | 0x80));
    v >>= 7;
  }
  s.push_back(char(uint8_t(v)));
}
uint64_t getVarint(std::string_view s, size_t& pos) {
  uint64_t v = 0;
  for (int shift = 0; shift < 64; shift += 7) {
    if (pos >= s.size()) throw std::runtime_error("corrupt voxel hits: truncated varint");
    uint8_t b = uint8_t(s[pos++]);
    v |= uint64_t(b & 0x7f) << shift;
    if (!(b & 0x80)) return v;
  }
  throw std::runtime_error("corrupt voxel hits: varint too long");
}
}  // namespace

void VoxelHits::validate() const {
  size_t n = coords.size();
  if (rays.size() != n || hits.size() != n || begin.size() != n + 1)
    throw std::runtime_error("corrupt voxel hits: per-voxel array sizes differ");
  if (begin[0] != 0 || begin[n] != faces.size() || faces.size() != counts.size())
    throw std::runtime_error("corrupt voxel hits: histogram ranges");
  for (size_t v = 0; v < n; ++v) {
    if (begin[v + 1] < begin[v]) throw std::runtime_error("corrupt voxel hits: histogram offsets decrease");
    if (hits[v] > rays[v] || hits[v] == 0) throw std::runtime_error("corrupt voxel hits: hit count out of range");
    uint32_t sum = 0;
    for (uint32_t k = begin[v]; k < begin[v + 1]; ++k) {
      if (faces[k] >= faceCount) throw std::runtime_error("corrupt voxel hits: face id out of range");
      if (k > begin[v] && faces[k] <= faces[k - 1]) throw std::runtime_error("corrupt voxel hits: face ids not sorted");
      if (counts[k] == 0) throw std::runtime_error("corrupt voxel hits: zero count");
      sum += counts[k];
    }
    if (sum == 0 || sum > hits[v]) throw std::runtime_error("corrupt voxel hits: histogram total out of range");
    if (v > 0 && !(coords[v - 1] < coords[v])) throw std::runtime_error("corrupt voxel hits: coordinates not sorted");
  }
}

void serializeVoxelHits(const VoxelHits& h, ByteWriter& w) {
  w.u32(kFormat);
  w.f64(h.voxelSize);
  w.pod(h.origin);
  w.u32(h.raysPerVoxel);
  w.u64(h.seed);
  w.str(h.sampling);
  w.u64(h.faceCount);
  w.u64(h.raysCast);
  w.vec(h.coords);
  w.vec(h.rays);
  w.vec(h.hits);
  // Histogram sizes and face ids as varints (face ids delta-coded within a voxel), counts raw.
  std::string s;
  s.reserve(h.faces.size() * 3 + h.coords.size());
  for (size_t v = 0; v < h.coords.size(); ++v) {
    putVarint(s, h.begin[v + 1] - h.begin[v]);
    uint32_t prev = 0;
    for (uint32_t k = h.begin[v]; k < h.begin[v + 1]; ++k) {
      putVarint(s, h.faces[k] - prev);
      prev = h.faces[k];
    }
  }
  w.str(s);
  w.vec(h.counts);
}

std::shared_ptr<const VoxelHits> deserializeVoxelHits(ByteReader& r) {
  if (r.u32() != kFormat) throw std::runtime_error("unsupported voxel hits format");
  auto h = std::make_shared<VoxelHits>();
  h->voxelSize = r.f64();
  h->origin = r.pod<std::array<double, 3>>();
  h->raysPerVoxel = r.u32();
  h->seed = r.u64();
  h->sampling = r.str();
  h->faceCount = r.u64();
  h->raysCast = r.u64();
  h->coords = r.vec<std::array<int32_t, 3>>();
  h->rays = r.vec<uint16_t>();
  h->hits = r.vec<uint16_t>();
  std::string s = r.str();
  h->counts = r.vec<uint16_t>();
  r.expectEnd();
  size_t n = h->coords.size();
  if (h->rays.size() != n || h->hits.size() != n) throw std::runtime_error("corrupt voxel hits: per-voxel array sizes differ");
  h->begin.resize(n + 1);
  h->begin[0] = 0;
  h->faces.reserve(h->counts.size());
  size_t pos = 0;
  for (size_t v = 0; v < n; ++v) {
    uint64_t m = getVarint(s, pos);
    if (m > h->counts.size() - h->faces.size()) throw std::runtime_error("corrupt voxel hits: histogram size");
    uint64_t prev = 0;
    for (uint64_t k = 0; k < m; ++k) {
      prev += getVarint(s, pos);
      if (prev > UINT32_MAX) throw std::runtime_error("corrupt voxel hits: face id");
      h->faces.push_back(uint32_t(prev));
    }
    h->begin[v + 1] = uint32_t(h->faces.size());
  }
  if (pos != s.size()) throw std::runtime_error("corrupt voxel hits: trailing histogram bytes");
  h->validate();
  return h;
}

void registerVoxelHitsType() {
  registerValueType<VoxelHits>(
      "Voxelization replay record (paper Sec. 5.2): per non-empty voxel its coordinate, rays cast, rays hit and a "
      "histogram of first-hit face ids, so voxel attributes are re-aggregated without casting rays.",
      serializeVoxelHits, deserializeVoxelHits, [](const VoxelHits& h) { return h.memoryBytes(); });
}

}  // namespace lodgraph
