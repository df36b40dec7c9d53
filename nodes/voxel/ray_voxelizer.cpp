// Artifact-free voxelization by ray casting: paper Sec. 5.2 (Eq. 5.1), Sec. 5.3 (Algorithm 1) and the
// naive cube baseline of Fig. 11(a). See voxelize.hpp for the sampling, alpha and determinism rules.
#include "voxel/ray_voxelizer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Morphology.h>
#include <tbb/parallel_for.h>

#include "lodgraph/data/volume.hpp"
#include "lodgraph/error.hpp"
#include "voxel/qmc.hpp"
#include "voxel/voxel_embree.hpp"

namespace lodgraph::voxel {

namespace {

constexpr double kGaussTrunc = 3.0;  // truncation of the Gaussian, in σ

inline float u24(uint64_t x, int k) { return float((x >> (k ? 8 : 40)) & 0xFFFFFF) * 0x1p-24f; }

void alphaFilter(const RTCFilterFunctionNArguments* args) {
  auto* scene = static_cast<const VoxelScene*>(args->geometryUserPtr);
  auto* ctx = reinterpret_cast<const AlphaContext*>(args->context);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    unsigned rayId = RTCRayN_id(args->ray, args->N, i);
    uint32_t face = scene->partialFace_[prim];
    if (alphaUniform(ctx->key, rayId, face) >= scene->partialCoverage_[prim]) args->valid[i] = 0;
  }
}

// Texture alpha test (ray_voxelizer.hpp): the alpha map at the hit's UV times the material opacity; MASK
// materials compare it with their cutoff, others use it as the stop probability of the same counter-based
// uniform number of (voxel, ray, face) as the coverage test.
void textureAlphaFilter(const RTCFilterFunctionNArguments* args) {
  auto* scene = static_cast<const VoxelScene*>(args->geometryUserPtr);
  auto* ctx = reinterpret_cast<const AlphaContext*>(args->context);
  const alpha::AlphaMaps& maps = *scene->alphaMaps_;
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    const TexAlpha& ta = scene->texAlpha_[prim];
    const float bu = RTCHitN_u(args->hit, args->N, i), bv = RTCHitN_v(args->hit, args->N, i), w0 = 1.f - bu - bv;
    const float u = w0 * ta.uv[0] + bu * ta.uv[2] + bv * ta.uv[4];
    const float v = w0 * ta.uv[1] + bu * ta.uv[3] + bv * ta.uv[5];
    const float a = maps.lookup(ta.map, u, v, ctx->thr) * ta.opacity;
    const bool accept = ta.cutoff >= 0.f ? a >= ta.cutoff
                                         : alphaUniform(ctx->key, RTCRayN_id(args->ray, args->N, i), scene->texFace_[prim]) < a;
    if (!accept) args->valid[i] = 0;
  }
}

// Akenine-Möller triangle/box overlap (separating axis test), box given by centre and half size.
bool triBoxOverlap(const std::array<double, 3>& c, double h, const std::array<double, 3>* tri) {
  using V = std::array<double, 3>;
  V v[3];
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) v[k][a] = tri[k][a] - c[a];
  auto sub = [](const V& a, const V& b) { return V{a[0] - b[0], a[1] - b[1], a[2] - b[2]}; };
  auto cross = [](const V& a, const V& b) {
    return V{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  auto dot = [](const V& a, const V& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  V e[3] = {sub(v[1], v[0]), sub(v[2], v[1]), sub(v[0], v[2])};
  // 9 edge cross axes
  for (int i = 0; i < 3; ++i)
    for (int a = 0; a < 3; ++a) {
      V axis{0, 0, 0};
      V unit{0, 0, 0};
      unit[a] = 1;
      axis = cross(unit, e[i]);
      double p0 = dot(axis, v[0]), p1 = dot(axis, v[1]), p2 = dot(axis, v[2]);
      double mn = std::min({p0, p1, p2}), mx = std::max({p0, p1, p2});
      double rad = h * (std::abs(axis[0]) + std::abs(axis[1]) + std::abs(axis[2]));
      if (mn > rad || mx < -rad) return false;
    }
  for (int a = 0; a < 3; ++a) {
    double mn = std::min({v[0][a], v[1][a], v[2][a]}), mx = std::max({v[0][a], v[1][a], v[2][a]});
    if (mn > h || mx < -h) return false;
  }
  V n = cross(e[0], e[1]);
  double d = dot(n, v[0]);
  double rad = h * (std::abs(n[0]) + std::abs(n[1]) + std::abs(n[2]));
  return std::abs(d) <= rad;
}

}  // namespace

double originSupport(Sampling s, double r, double sigma) {
  return s == Sampling::Naive ? 0.5 * r : (0.5 + kGaussTrunc * sigma) * r;
}

int candidateDilation(Sampling s, double sigma) {
  if (s == Sampling::Naive) return 0;  // rays are clipped to the voxel's own cube
  // A voxel c needs a triangle point p with |p - centre_c|_inf <= support + r (ray length). p lies in
  // an overlapped cell a with |p - centre_a|_inf <= r/2, so |c - a|_inf <= (support + 1.5 r) / r.
  double reach = originSupport(s, 1.0, sigma) + 1.5;
  return int(std::floor(reach + 1e-9));
}

namespace {
// Inverse CDF of the standard normal truncated to [-T, T], tabulated on kInvN intervals of u in [0,1].
constexpr int kInvN = 8192;
struct InvNormalTable {
  float x[kInvN + 1];
  InvNormalTable() {
    const double T = kGaussTrunc;
    auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
    double lo = Phi(-T), hi = Phi(T);
    for (int i = 0; i <= kInvN; ++i) {
      double u = lo + (hi - lo) * double(i) / kInvN;
      // bisection on Phi (monotone), 60 steps: exact to double precision
      double a = -T, b = T;
      for (int it = 0; it < 60; ++it) {
        double m = 0.5 * (a + b);
        (Phi(m) < u ? a : b) = m;
      }
      x[i] = float(0.5 * (a + b));
    }
    x[0] = float(-T);
    x[kInvN] = float(T);
  }
};
const InvNormalTable& invNormal() {
  static const InvNormalTable t;
  return t;
}
inline float truncNormal(const InvNormalTable& t, float u) {  // u in [0,1)
  float f = u * kInvN;
  int i = int(f);
  float w = f - float(i);
  return t.x[i] + w * (t.x[i + 1] - t.x[i]);
}
}  // namespace

const char* samplingName(Sampling s) {
  return s == Sampling::Naive ? "naive" : s == Sampling::Sobol ? "sobol" : "random";
}

namespace {
// The unscrambled Sobol points of the first kSobolTableSize ray indices (20 KB), beyond that computed.
constexpr uint32_t kSobolTableSize = 1024;
struct SobolTable {
  uint32_t x[kSobolTableSize][5];
  SobolTable() {
    for (uint32_t j = 0; j < kSobolTableSize; ++j)
      for (int d = 0; d < 5; ++d) x[j][d] = qmc::sobol(j, d);
  }
};
const SobolTable& sobolTable() {
  static const SobolTable t;
  return t;
}
// The Sobol inverse CDF of cube ⊗ N(0, σ), built once per σ (Algorithm 1's σ on first use).
const qmc::CubeGaussInverseCdf& cubeGaussInverse(double sigma) {
  static const qmc::CubeGaussInverseCdf algorithm1(kAlgorithm1Sigma, kGaussTrunc);
  if (sigma == kAlgorithm1Sigma) return algorithm1;
  thread_local double lastSigma = -1;  // per-voxel calls: skip the lock when σ repeats (tables are never freed)
  thread_local const qmc::CubeGaussInverseCdf* last = nullptr;
  if (last && sigma == lastSigma) return *last;
  static std::mutex m;
  static std::map<double, std::unique_ptr<qmc::CubeGaussInverseCdf>> tables;
  std::lock_guard<std::mutex> lock(m);
  auto& t = tables[sigma];
  if (!t) t = std::make_unique<qmc::CubeGaussInverseCdf>(sigma, kGaussTrunc);
  lastSigma = sigma;
  last = t.get();
  return *t;
}
}  // namespace

VoxelRaySampler::VoxelRaySampler(uint64_t k, const std::array<double, 3>& c, double rr, Sampling ss, double sg)
    : key(k), centre(c), r(rr), s(ss), sigma(sg) {
  for (int d = 0; d < 5; ++d) scramble[d] = 0;
  if (s == Sampling::Sobol) {
    inv = &cubeGaussInverse(sigma);
    uint64_t a = mix64(key ^ 0x3c6ef372fe94f82bULL), b = mix64(a ^ 0xa54ff53a5f1d36f1ULL),
             c2 = mix64(b ^ 0x510e527fade682d1ULL);
    scramble[0] = uint32_t(a);
    scramble[1] = uint32_t(a >> 32);
    scramble[2] = uint32_t(b);
    scramble[3] = uint32_t(b >> 32);
    scramble[4] = uint32_t(c2);
  }
}

namespace {
// The body of VoxelRaySampler::sample, forced inline into the ray-casting loop.
[[gnu::always_inline]] inline RaySample sampleImpl(const VoxelRaySampler& vs, uint32_t j) {
  const uint64_t key = vs.key;
  const auto& centre = vs.centre;
  const double r = vs.r;
  const Sampling s = vs.s;
  const uint32_t* scramble = vs.scramble;
  RaySample out;
  if (s == Sampling::Sobol) {
    // Point j of this voxel's Owen-scrambled Sobol sequence (qmc.hpp).
    uint32_t x[5] = {0, 0, 0, 0, 0};
    if (j < kSobolTableSize) {
      const uint32_t* t = sobolTable().x[j];
      for (int d = 0; d < 5; ++d) x[d] = t[d];
    } else {
      const auto& M = qmc::sobolMatrices();
      for (int k = 0; (j >> k) != 0; ++k)
        if ((j >> k) & 1u)
          for (int d = 0; d < 5; ++d) x[d] ^= M.v[d][k];
    }
    // Origin axes from dims 0-2, direction from dims 3 (cos theta) and 4 (azimuth): of the assignments
    // measured (tests/unit/test_voxel_sobol.cpp, plane and oak_medium RMS) the lowest error.
    float u0 = float(qmc::owenScramble(x[3], scramble[3]) >> 8) * 0x1p-24f;
    float u1 = float(qmc::owenScramble(x[4], scramble[4]) >> 8) * 0x1p-24f;
    float z = 1.f - 2.f * u0;
    float sxy = std::sqrt(std::max(0.f, 1.f - z * z));
    float phi = 6.2831853071795864f * u1;
    out.dir = {sxy * std::cos(phi), sxy * std::sin(phi), z};
    const auto& inv = *vs.inv;
    for (int a = 0; a < 3; ++a) {
      double u = double(qmc::owenScramble(x[a], scramble[a])) * 0x1p-32;
      out.org[a] = float(centre[a] + inv(u) * r);
    }
    out.tfar = float(r);
    return out;
  }
  // Counter-based stream of the ray: value k is mix64(base + k·golden) (CounterRng). Values 1 (z) and
  // 2 (azimuth disc point) are followed by one value per rejected disc point, then the cube (and the
  // Gaussian) values. Values 3-5 are computed speculatively for the no-rejection case (pi/4 of the
  // rays) so that the independent hashes overlap; the stream is the same either way.
  CounterRng rng(mix64(key + 0x632be59bd9b4e019ULL * (uint64_t(j) + 1)));
  auto at = [&](uint64_t k) { return mix64(rng.base + k * 0x9e3779b97f4a7c15ULL); };
  uint64_t a = at(1), b = at(2), d = at(3), e = at(4), g = at(5);
  float z = 1.f - 2.f * u24(a, 0);
  float sxy = std::sqrt(std::max(0.f, 1.f - z * z));
  // Uniform azimuth via a uniform point in the unit disc (rejection, acceptance pi/4).
  float px = 2.f * u24(b, 0) - 1.f, py = 2.f * u24(b, 1) - 1.f, q = px * px + py * py;
  if (!(q < 1.f && q > 1e-12f)) {
    uint64_t k = 2;
    do {
      uint64_t c = at(++k);
      px = 2.f * u24(c, 0) - 1.f;
      py = 2.f * u24(c, 1) - 1.f;
      q = px * px + py * py;
    } while (!(q < 1.f && q > 1e-12f));
    d = at(k + 1);
    e = at(k + 2);
    g = at(k + 3);
  }
  float inv = 1.f / q;
  out.dir = {sxy * (px * px - py * py) * inv, sxy * 2.f * px * py * inv, z};
  float off[3] = {u24(d, 0) - 0.5f, u24(d, 1) - 0.5f, u24(e, 0) - 0.5f};
  if (s == Sampling::Random) {
    const InvNormalTable& t = invNormal();
    const float sg = float(vs.sigma);
    off[0] += sg * truncNormal(t, u24(e, 1));
    off[1] += sg * truncNormal(t, u24(g, 0));
    off[2] += sg * truncNormal(t, u24(g, 1));
  }
  for (int k = 0; k < 3; ++k) out.org[k] = float(centre[k] + double(off[k]) * r);
  out.tfar = float(r);
  if (s == Sampling::Naive) {
    double t = 1.0;  // in voxel sizes
    for (int k = 0; k < 3; ++k) {
      double dd = out.dir[k];
      if (dd > 0) t = std::min(t, (0.5 - off[k]) / dd);
      else if (dd < 0) t = std::min(t, (-0.5 - off[k]) / dd);
    }
    out.tfar = float(std::max(0.0, t) * r);
  }
  return out;
}
}  // namespace

RaySample VoxelRaySampler::sample(uint32_t j) const { return sampleImpl(*this, j); }

RaySample sampleRay(uint64_t key, uint32_t j, const std::array<double, 3>& centre, double r, Sampling s, double sigma) {
  return VoxelRaySampler(key, centre, r, s, sigma).sample(j);
}

// ---- Embree scene ------------------------------------------------------------------------------
VoxelScene::VoxelScene(const TriangleSoup& soup) {
  device_ = rtcNewDevice(nullptr);
  if (!device_) throw ComputeError("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  scene_ = rtcNewScene(device_);
  rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
  std::vector<uint32_t> opaque, partial, textured;
  const bool anyTex = !soup.texAlpha.empty();
  if (anyTex && (soup.texAlpha.size() != soup.triangles.size() || !soup.alphaMaps))
    throw InputError("voxelize: texture alpha needs one record per triangle and the alpha maps");
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    if (anyTex && soup.texAlpha[t].map >= 0) {
      if (size_t(soup.texAlpha[t].map) >= soup.alphaMaps->size()) throw InputError("voxelize: alpha map index out of range");
      textured.push_back(uint32_t(t));
      continue;
    }
    float c = soup.coverage.empty() ? 1.f : soup.coverage[t];
    if (!(c > 0.f)) continue;  // never hit (also drops NaN coverage; callers validate the range)
    (c >= 1.f ? opaque : partial).push_back(uint32_t(t));
  }
  auto addGeom = [&](const std::vector<uint32_t>& tris, RTCFilterFunctionN filter) -> unsigned {
    if (tris.empty()) return RTC_INVALID_GEOMETRY_ID;
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Each geometry gets its own compact vertex buffer (3 vertices per triangle; +1 float4 padding).
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), tris.size() * 3 + 1));
    auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(uint32_t), tris.size()));
    for (size_t i = 0; i < tris.size(); ++i) {
      const auto& tri = soup.triangles[tris[i]];
      for (int k = 0; k < 3; ++k) {
        const auto& p = soup.positions[tri[k]];
        for (int a = 0; a < 3; ++a) vb[(3 * i + k) * 3 + a] = p[a];
        ib[3 * i + k] = uint32_t(3 * i + k);
      }
    }
    vb[tris.size() * 9 + 0] = vb[tris.size() * 9 + 1] = vb[tris.size() * 9 + 2] = 0.f;
    if (filter) {
      rtcSetGeometryUserData(g, this);
      rtcSetGeometryIntersectFilterFunction(g, filter);
      rtcSetGeometryOccludedFilterFunction(g, filter);
    }
    rtcCommitGeometry(g);
    unsigned id = rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    return id;
  };
  for (uint32_t t : opaque) opaqueFace_.push_back(soup.faceIds[t]);
  for (uint32_t t : partial) {
    partialFace_.push_back(soup.faceIds[t]);
    partialCoverage_.push_back(soup.coverage[t]);
  }
  for (uint32_t t : textured) {
    texFace_.push_back(soup.faceIds[t]);
    texAlpha_.push_back(soup.texAlpha[t]);
  }
  if (!textured.empty()) alphaMaps_ = soup.alphaMaps;
  opaqueGeom_ = addGeom(opaque, nullptr);
  partialGeom_ = addGeom(partial, alphaFilter);
  texGeom_ = addGeom(textured, textureAlphaFilter);
  rtcCommitScene(scene_);
  if (rtcGetDeviceError(device_) != RTC_ERROR_NONE) throw ComputeError("Embree: scene build failed");
}

VoxelScene::~VoxelScene() {
  if (scene_) rtcReleaseScene(scene_);
  if (device_) rtcReleaseDevice(device_);
}

// ---- candidate voxels --------------------------------------------------------------------------
std::vector<std::array<int32_t, 3>> candidateVoxels(const TriangleSoup& soup, double r,
                                                    const std::array<double, 3>& origin, Sampling s,
                                                    Interrupter& intr, double sigma) {
  ensureOpenVdbInitialized();
  openvdb::MaskGrid::Ptr mask = openvdb::MaskGrid::create(false);
  auto acc = mask->getAccessor();
  const double lim = 1.0e9;
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    if ((t & 16383) == 0) intr.checkpoint(0.05f * float(t) / float(std::max<size_t>(1, soup.triangles.size())));
    if (!mayHit(soup, t)) continue;
    std::array<double, 3> tri[3];
    int lo[3], hi[3];
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) tri[k][a] = soup.positions[soup.triangles[t][k]][a];
    long cells = 1;
    for (int a = 0; a < 3; ++a) {
      double mn = std::min({tri[0][a], tri[1][a], tri[2][a]}), mx = std::max({tri[0][a], tri[1][a], tri[2][a]});
      double fl = std::floor((mn - origin[a]) / r), fh = std::floor((mx - origin[a]) / r);
      if (!(std::abs(fl) < lim && std::abs(fh) < lim))
        throw InputError("triangle " + std::to_string(t) + " (face " + std::to_string(soup.faceIds[t]) +
                         ") lies outside the voxel grid's range (non-finite or > 1e9 voxels from the origin)");
      lo[a] = int(fl);
      hi[a] = int(fh);
      cells *= long(hi[a] - lo[a] + 1);
    }
    bool exact = cells > 8;  // large triangles: keep only the cells the triangle really overlaps
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) {
          if (exact) {
            std::array<double, 3> c = voxelCentre({x, y, z}, origin, r);
            if (!triBoxOverlap(c, 0.5 * r * (1 + 1e-6), tri)) continue;
          }
          acc.setValueOn(openvdb::Coord(x, y, z));
        }
  }
  openvdb::tools::dilateActiveValues(mask->tree(), candidateDilation(s, sigma), openvdb::tools::NN_FACE_EDGE_VERTEX,
                                     openvdb::tools::EXPAND_TILES);
  std::vector<std::array<int32_t, 3>> out;
  out.reserve(size_t(mask->activeVoxelCount()));
  for (auto it = mask->tree().cbeginValueOn(); it; ++it) {
    openvdb::CoordBBox bb;
    it.getBoundingBox(bb);
    for (auto c = bb.begin(); c; ++c) out.push_back({(*c)[0], (*c)[1], (*c)[2]});
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// ---- ray casting -------------------------------------------------------------------------------
namespace {
struct ChunkOut {
  std::vector<uint32_t> voxel;  // index into the candidate list
  std::vector<uint16_t> hits;
  std::vector<uint16_t> nEntries;
  std::vector<uint32_t> faces;
  std::vector<uint16_t> counts;
};

void castVoxel(const VoxelScene& scene, const std::array<int32_t, 3>& c, uint32_t vi, const VoxelizeParams& p,
               alpha::PerThread* thr, std::vector<uint32_t>& scratch, ChunkOut& out) {
  const double r = p.voxelSize;
  const uint64_t key = voxelKey(c, p.seed);
  const auto centre = voxelCentre(c, p.origin, r);
  const VoxelRaySampler sampler(key, centre, r, p.sampling, p.originSigma);
  AlphaContext ctx;
  rtcInitIntersectContext(&ctx.base);
  ctx.key = key;
  ctx.thr = thr;
  uint32_t hits = 0;
  scratch.clear();
  const uint32_t attrLimit = p.attributeHits > 0 ? uint32_t(p.attributeHits) : UINT32_MAX;
  if (p.trace == TraceMode::Packet16) {
    for (uint32_t j0 = 0; j0 < uint32_t(p.rays); j0 += 16) {
      alignas(64) RTCRayHit16 rh;
      alignas(64) int valid[16];
      for (uint32_t l = 0; l < 16; ++l) {
        uint32_t j = j0 + l;
        if (j >= uint32_t(p.rays)) {
          valid[l] = 0;
          rh.ray.org_x[l] = rh.ray.org_y[l] = rh.ray.org_z[l] = 0.f;
          rh.ray.dir_x[l] = rh.ray.dir_y[l] = 0.f;
          rh.ray.dir_z[l] = 1.f;
          rh.ray.tnear[l] = 0.f;
          rh.ray.tfar[l] = -1.f;
          rh.ray.mask[l] = 0;
          rh.ray.id[l] = j;
          rh.ray.time[l] = 0.f;
          rh.ray.flags[l] = 0;
          rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
          continue;
        }
        valid[l] = -1;
        RaySample s = sampleImpl(sampler, j);
        rh.ray.org_x[l] = s.org[0]; rh.ray.org_y[l] = s.org[1]; rh.ray.org_z[l] = s.org[2];
        rh.ray.dir_x[l] = s.dir[0]; rh.ray.dir_y[l] = s.dir[1]; rh.ray.dir_z[l] = s.dir[2];
        rh.ray.tnear[l] = 0.f; rh.ray.tfar[l] = s.tfar; rh.ray.time[l] = 0.f; rh.ray.mask[l] = 0xFFFFFFFFu;
        rh.ray.id[l] = j; rh.ray.flags[l] = 0;
        rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, scene.scene(), &ctx.base, &rh);
      for (uint32_t l = 0; l < 16; ++l) {
        if (!valid[l] || rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID) continue;
        ++hits;
        if (scratch.size() < attrLimit) scratch.push_back(scene.faceOf(rh.hit.geomID[l], rh.hit.primID[l]));
      }
    }
  }
  for (uint32_t j = 0; p.trace != TraceMode::Packet16 && j < uint32_t(p.rays); ++j) {
    RaySample s = sampleImpl(sampler, j);
    if (p.trace == TraceMode::OccludedThenIntersect) {
      RTCRay ray;
      ray.org_x = s.org[0]; ray.org_y = s.org[1]; ray.org_z = s.org[2];
      ray.dir_x = s.dir[0]; ray.dir_y = s.dir[1]; ray.dir_z = s.dir[2];
      ray.tnear = 0.f; ray.tfar = s.tfar; ray.time = 0.f; ray.mask = 0xFFFFFFFFu; ray.id = j; ray.flags = 0;
      rtcOccluded1(scene.scene(), &ctx.base, &ray);
      if (!(ray.tfar < 0.f)) continue;
      ++hits;
      if (scratch.size() >= attrLimit) continue;
    }
    RTCRayHit rh;
    rh.ray.org_x = s.org[0]; rh.ray.org_y = s.org[1]; rh.ray.org_z = s.org[2];
    rh.ray.dir_x = s.dir[0]; rh.ray.dir_y = s.dir[1]; rh.ray.dir_z = s.dir[2];
    rh.ray.tnear = 0.f; rh.ray.tfar = s.tfar; rh.ray.time = 0.f; rh.ray.mask = 0xFFFFFFFFu; rh.ray.id = j;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene.scene(), &ctx.base, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;  // (occluded mode: float-level disagreement, rare)
    if (p.trace == TraceMode::Intersect) ++hits;
    if (scratch.size() < attrLimit) scratch.push_back(scene.faceOf(rh.hit.geomID, rh.hit.primID));
  }
  if (hits == 0 || scratch.empty()) return;
  std::sort(scratch.begin(), scratch.end());
  out.voxel.push_back(vi);
  out.hits.push_back(uint16_t(hits));
  uint16_t n = 0;
  for (size_t k = 0; k < scratch.size();) {
    size_t e = k;
    while (e < scratch.size() && scratch[e] == scratch[k]) ++e;
    out.faces.push_back(scratch[k]);
    out.counts.push_back(uint16_t(e - k));
    ++n;
    k = e;
  }
  out.nEntries.push_back(n);
}
}  // namespace

namespace {
void validateInputs(const TriangleSoup& soup, const VoxelizeParams& p) {
  if (!(p.voxelSize > 0) || !std::isfinite(p.voxelSize)) throw ParamError("voxel_size", "must be a finite value > 0");
  if (p.rays < 1 || p.rays > 65535) throw ParamError("rays", "must be in [1, 65535]");
  if (p.attributeHits < 0) throw ParamError("attribute_hits", "must be >= 0");
  if (!(p.originSigma >= 0 && p.originSigma <= 2)) throw ParamError("origin_sigma", "must be in [0, 2]");
  if (soup.faceIds.size() != soup.triangles.size() || (!soup.coverage.empty() && soup.coverage.size() != soup.triangles.size()) ||
      (!soup.texAlpha.empty() && soup.texAlpha.size() != soup.triangles.size()))
    throw InputError("voxelize: per-triangle arrays do not match the triangle count");
  for (const auto& t : soup.triangles)
    for (uint32_t v : t)
      if (v >= soup.positions.size()) throw InputError("voxelize: vertex index out of range");
  float maxAbs = 0.f;
  for (const auto& q : soup.positions)
    for (float x : q) {
      if (!std::isfinite(x)) throw InputError("voxelize: non-finite vertex position");
      maxAbs = std::max(maxAbs, std::abs(x));
    }
  // Positions, ray origins and hits are single precision (Embree; the ray origins are voxel centres plus offsets,
  // computed in double near the geometry, whatever the grid origin): far from the world origin they are quantized
  // to the float spacing there, and once that is a sizeable fraction of a voxel the origins' pdf no longer sums
  // to a constant over the voxels (Sec. 5.3), bringing back the aliasing the sampling removes. Refused above
  // 1/64 voxel (|x| > 2^17 r, e.g. 1.3 km at r = 1 cm) instead of silently degrading.
  const double ulp = double(std::nextafter(maxAbs, std::numeric_limits<float>::infinity()) - maxAbs);
  if (ulp > p.voxelSize / 64)
    throw InputError("voxelize: coordinates up to " + std::to_string(maxAbs) + " are too far from the origin for voxel size " +
                     std::to_string(p.voxelSize) + " (single-precision positions are quantized to " +
                     std::to_string(ulp / p.voxelSize) + " voxel, limit 1/64): move the asset nearer the origin");
}
VoxelHits emptyRecord(const TriangleSoup& soup, const VoxelizeParams& p) {
  VoxelHits h;
  h.voxelSize = p.voxelSize;
  h.origin = p.origin;
  h.raysPerVoxel = uint32_t(p.rays);
  h.seed = p.seed;
  h.sampling = samplingName(p.sampling);
  // Provenance (VDB metadata "sampling"): a non-default origin σ is named; Algorithm 1's keeps the bare name.
  if (p.sampling != Sampling::Naive && p.originSigma != kAlgorithm1Sigma) {
    char b[48];
    std::snprintf(b, sizeof b, " origin_sigma=%g", p.originSigma);
    h.sampling += b;
  }
  h.faceCount = soup.faceCount;
  h.begin.push_back(0);

  return h;
}
}  // namespace

VoxelHits castVoxels(const VoxelScene& scene, const TriangleSoup& soup, const std::vector<std::array<int32_t, 3>>& cand,
                     const VoxelizeParams& p, Interrupter& intr) {
  validateInputs(soup, p);
  VoxelHits h = emptyRecord(soup, p);
  if (cand.empty() || scene.empty()) return h;
  h.raysCast = uint64_t(cand.size()) * uint64_t(p.rays);
  constexpr size_t kChunk = 256, kBatch = 64;
  const size_t nChunks = (cand.size() + kChunk - 1) / kChunk;
  for (size_t b0 = 0; b0 < nChunks; b0 += kBatch) {
    intr.checkpoint(0.05f + 0.95f * float(b0) / float(nChunks));
    size_t b1 = std::min(nChunks, b0 + kBatch);
    std::vector<ChunkOut> outs(b1 - b0);
    tbb::parallel_for(size_t(b0), b1, [&](size_t ci) {
      ChunkOut& o = outs[ci - b0];
      std::vector<uint32_t> scratch;
      scratch.reserve(size_t(p.rays));
      alpha::PerThread* thr = scene.textured() ? alpha::perThread() : nullptr;
      size_t v1 = std::min(cand.size(), (ci + 1) * kChunk);
      for (size_t v = ci * kChunk; v < v1; ++v) castVoxel(scene, cand[v], uint32_t(v), p, thr, scratch, o);
    });
    if (scene.textured() && scene.alphaMaps()->failed()) throw InputError(scene.alphaMaps()->firstError());
    for (auto& o : outs) {
      size_t e = 0;
      for (size_t k = 0; k < o.voxel.size(); ++k) {
        h.coords.push_back(cand[o.voxel[k]]);
        h.rays.push_back(uint16_t(p.rays));
        h.hits.push_back(o.hits[k]);
        for (uint16_t m = 0; m < o.nEntries[k]; ++m, ++e) {
          h.faces.push_back(o.faces[e]);
          h.counts.push_back(o.counts[e]);
        }
        if (h.faces.size() > UINT32_MAX) throw ComputeError("voxelize: face histogram exceeds 4G entries");
        h.begin.push_back(uint32_t(h.faces.size()));
      }
    }
  }
  intr.checkpoint(1.f);
  return h;
}


VoxelHits voxelize(const TriangleSoup& soup, const VoxelizeParams& p, Interrupter& intr) {
  validateInputs(soup, p);
  auto cand = candidateVoxels(soup, p.voxelSize, p.origin, p.sampling, intr, p.originSigma);
  if (cand.empty()) return emptyRecord(soup, p);
  VoxelScene scene(soup);
  return castVoxels(scene, soup, cand, p, intr);
}

}  // namespace lodgraph::voxel
