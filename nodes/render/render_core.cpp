// Renderer for appearance evaluation: Loubet & Neyret 2017, Sec. 6.3 (rendering LoDs: per-triangle
// diffuse + SGGX specular surfaces, microflake volumes with SGGX phase functions) and Fig. 12
// (image-space occlusion error). Model and approximations: see render.hpp.
#include "render/render_core.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <set>

#include <embree3/rtcore.h>
#include <OpenImageIO/texture.h>
#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "common/alpha_maps.hpp"
#include "lodgraph/error.hpp"
#include "render/sggx.hpp"

namespace lodgraph::render {

namespace {

// ---------------------------------------------------------------------------------------------
// Counter-based random numbers.
inline uint64_t mix64(uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}
inline uint64_t hashKey(uint64_t a, uint64_t b) { return mix64(a ^ mix64(b + 0x9e3779b97f4a7c15ULL)); }
inline double uniform01(uint64_t h) { return double(mix64(h) >> 11) * (1.0 / 9007199254740992.0); }

enum Purpose : uint64_t { kJitter = 1, kAlphaPrimary = 2, kAlphaShadowSurf = 3, kAlphaShadowVol = 4, kScatter = 5, kVndf = 6 };

inline double dot3(const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 normalize(V3 v) {
  double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(l > 0)) return {0, 0, 0};
  return {v[0] / l, v[1] / l, v[2] / l};
}
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Per-face record of the alpha-tested geometry.
struct PartialFace {
  uint32_t face;
  int32_t alphaMap;     // index into *MeshScene::maps, -1: constant coverage
  float coverage;       // constant coverage (alphaMap < 0) or the material opacity (alphaMap >= 0)
  float cutoff;         // >= 0: MASK test; < 0: stochastic
  float uv[6];
};

struct RayCtx {
  RTCIntersectContext base;
  uint64_t key = 0;  // per ray sample and purpose
  alpha::PerThread* thr = nullptr;
  const struct MeshScene* scene = nullptr;
};

struct MeshScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  unsigned opaqueGeom = RTC_INVALID_GEOMETRY_ID, partialGeom = RTC_INVALID_GEOMETRY_ID;
  std::vector<uint32_t> opaqueFace;
  std::vector<PartialFace> partial;
  std::unique_ptr<alpha::AlphaMaps> maps;  // Textures mode: the used materials' alpha maps
  // Per input face shading data.
  std::vector<std::array<float, 3>> normal, albedo, specular;
  std::vector<S6> sggx;
  bool anySpecular = false;

  ~MeshScene() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  double alphaAt(const PartialFace& pf, float bu, float bv, alpha::PerThread* thr) const {
    if (pf.alphaMap < 0) return pf.coverage;
    const float w0 = 1.f - bu - bv;
    const float u = w0 * pf.uv[0] + bu * pf.uv[2] + bv * pf.uv[4];
    const float v = w0 * pf.uv[1] + bu * pf.uv[3] + bv * pf.uv[5];
    return double(maps->lookup(pf.alphaMap, u, v, thr)) * pf.coverage;
  }
};

void alphaFilter(const RTCFilterFunctionNArguments* args) {
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const auto* ctx = reinterpret_cast<const RayCtx*>(args->context);
    const MeshScene* S = ctx->scene;
    const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
    const PartialFace& pf = S->partial[prim];
    const double a = S->alphaAt(pf, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i), ctx->thr);
    bool accept;
    if (pf.cutoff >= 0.f) accept = a >= pf.cutoff;
    else accept = uniform01(hashKey(ctx->key, pf.face)) < a;
    if (!accept) args->valid[i] = 0;
  }
}

std::string meshWhere(const Mesh& m) { return m.sourceName.empty() ? std::string("mesh") : m.sourceName; }

std::unique_ptr<MeshScene> buildMeshScene(const Mesh& m, AlphaSource alpha) {
  auto S = std::make_unique<MeshScene>();
  const std::string where = meshWhere(m);
  const size_t nf = m.faceCount();
  S->normal.resize(nf);
  S->albedo.resize(nf);
  S->specular.resize(nf);
  S->sggx.resize(nf);
  // Alpha maps of used materials.
  std::vector<int> matMap(m.materials.size(), -1);
  if (alpha == AlphaSource::Textures) {
    S->maps = std::make_unique<alpha::AlphaMaps>(m);
    for (size_t i = 0; i < m.materials.size(); ++i) matMap[i] = S->maps->mapOfMaterial(int(i));
  }
  std::vector<std::array<float, 3>> verts;
  verts.reserve(m.vertexCount());
  if (const int64_t bad = firstNonFiniteVertex(m.om()); bad >= 0)
    throw InputError("vertex " + std::to_string(bad) + " has a non-finite position", where);
  for (auto v : m.om().vertices()) {
    auto p = m.om().point(v);
    verts.push_back({float(p[0]), float(p[1]), float(p[2])});
  }
  std::vector<std::array<uint32_t, 3>> opaqueTri, partialTri;
  for (auto f : m.om().faces()) {
    const size_t fi = size_t(f.idx());
    std::array<uint32_t, 3> t;
    OpenMesh::Vec3d p[3];
    float uv[6];
    int k = 0;
    for (auto h : m.om().fh_range(f)) {
      auto vh = m.om().to_vertex_handle(h);
      t[k] = uint32_t(vh.idx());
      p[k] = m.om().point(vh);
      auto tc = m.om().texcoord2D(h);
      uv[2 * k] = tc[0];
      uv[2 * k + 1] = tc[1];
      ++k;
    }
    if (k != 3) throw InputError("face " + std::to_string(fi) + " is not a triangle", where);
    OpenMesh::Vec3d n = OpenMesh::cross(p[1] - p[0], p[2] - p[0]);
    double nl = n.norm();
    if (nl > 0) n /= nl;
    S->normal[fi] = {float(n[0]), float(n[1]), float(n[2])};
    S->albedo[fi] = m.albedo[f];
    S->specular[fi] = m.specular[f];
    const Sggx& sg = m.sggx[f];
    for (int c = 0; c < 6; ++c) S->sggx[fi][c] = sg[c];
    for (float x : S->specular[fi])
      if (x > 0) S->anySpecular = true;
    // Alpha decision.
    const int mi = m.material[f];
    const bool hasMat = mi >= 0 && size_t(mi) < m.materials.size();
    PartialFace pf{};
    pf.face = uint32_t(fi);
    pf.alphaMap = -1;
    pf.cutoff = -1.f;
    float cov = m.coverage[f];
    if (alpha == AlphaSource::Textures && hasMat) {
      const Material& mt = m.materials[mi];
      if (matMap[mi] >= 0) {
        pf.alphaMap = matMap[mi];
        cov = mt.opacity;
        pf.cutoff = mt.alphaCutoff >= 0 ? mt.alphaCutoff : -1.f;
      } else {
        cov = mt.alphaCutoff >= 0 ? (mt.opacity >= mt.alphaCutoff ? 1.f : 0.f) : mt.opacity;
      }
    }
    if (!(cov >= 0.f && cov <= 1.f))
      throw InputError("face " + std::to_string(fi) + " has coverage " + std::to_string(cov) + " outside [0,1]", where);
    pf.coverage = cov;
    if (pf.alphaMap < 0 && cov >= 1.f) {
      opaqueTri.push_back(t);
      S->opaqueFace.push_back(uint32_t(fi));
    } else if (pf.alphaMap >= 0 || cov > 0.f) {
      std::copy(uv, uv + 6, pf.uv);
      partialTri.push_back(t);
      S->partial.push_back(pf);
    }
  }
  S->device = rtcNewDevice(nullptr);
  if (!S->device) throw ComputeError("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  S->scene = rtcNewScene(S->device);
  rtcSetSceneBuildQuality(S->scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(S->scene, RTC_SCENE_FLAG_ROBUST);
  auto addGeom = [&](const std::vector<std::array<uint32_t, 3>>& tris, bool filtered) -> unsigned {
    if (tris.empty()) return RTC_INVALID_GEOMETRY_ID;
    RTCGeometry g = rtcNewGeometry(S->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), verts.size() + 1));
    auto* ib = static_cast<uint32_t*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), tris.size()));
    if (!vb || !ib) throw ComputeError("Embree: out of memory building the render scene");
    for (size_t i = 0; i < verts.size(); ++i)
      for (int c = 0; c < 3; ++c) vb[3 * i + c] = verts[i][c];
    for (size_t i = 0; i < tris.size(); ++i)
      for (int c = 0; c < 3; ++c) ib[3 * i + c] = tris[i][c];
    if (filtered) {
      rtcSetGeometryIntersectFilterFunction(g, alphaFilter);
      rtcSetGeometryOccludedFilterFunction(g, alphaFilter);
    }
    rtcCommitGeometry(g);
    unsigned id = rtcAttachGeometry(S->scene, g);
    rtcReleaseGeometry(g);
    return id;
  };
  S->opaqueGeom = addGeom(opaqueTri, false);
  S->partialGeom = addGeom(partialTri, true);
  rtcCommitScene(S->scene);
  if (rtcGetDeviceError(S->device) != RTC_ERROR_NONE) throw ComputeError("Embree: render scene build failed");
  return S;
}

// ---------------------------------------------------------------------------------------------
// Volume: exact integration of a per-voxel constant medium by 3D DDA.

struct VolumeScene {
  openvdb::FloatGrid::ConstPtr density;
  openvdb::Vec3SGrid::ConstPtr diag, offd, albedo, specular;
  openvdb::math::Transform::ConstPtr xf;
  openvdb::CoordBBox box;  // active voxels of density
  bool empty = true;
};

struct VolumeAcc {
  openvdb::FloatGrid::ConstAccessor d;
  std::unique_ptr<openvdb::Vec3SGrid::ConstAccessor> g, o, a, s;
  explicit VolumeAcc(const VolumeScene& V) : d(V.density->getConstAccessor()) {
    if (V.diag) g = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(V.diag->getConstAccessor());
    if (V.offd) o = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(V.offd->getConstAccessor());
    if (V.albedo) a = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(V.albedo->getConstAccessor());
    if (V.specular) s = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(V.specular->getConstAccessor());
  }
  S6 sggx(const openvdb::Coord& c) {
    S6 S{1, 1, 1, 0, 0, 0};
    if (g) {
      auto v = g->getValue(c);
      S[0] = v[0]; S[1] = v[1]; S[2] = v[2];
    }
    if (o) {
      auto v = o->getValue(c);
      S[3] = v[0]; S[4] = v[1]; S[5] = v[2];
    }
    return S;
  }
};

std::unique_ptr<VolumeScene> buildVolumeScene(const Volume& vol) {
  auto V = std::make_unique<VolumeScene>();
  auto base = vol.find("density");
  if (!base) throw InputError("volume has no 'density' grid", "volume");
  V->density = openvdb::GridBase::constGrid<openvdb::FloatGrid>(base);
  if (!V->density) throw InputError("volume grid 'density' is not a FloatGrid", "volume");
  V->xf = V->density->constTransformPtr();
  if (!V->xf->isLinear()) throw InputError("volume 'density' grid has a non-linear transform", "volume");
  auto vec = [&](const char* name) -> openvdb::Vec3SGrid::ConstPtr {
    auto b = vol.find(name);
    if (!b) return nullptr;
    auto g = openvdb::GridBase::constGrid<openvdb::Vec3SGrid>(b);
    if (!g) throw InputError(std::string("volume grid '") + name + "' is not a Vec3SGrid", "volume");
    if (!(g->constTransform() == *V->xf))
      throw InputError(std::string("volume grid '") + name + "' has a different transform than 'density'", "volume");
    return g;
  };
  V->diag = vec("sggx_diag");
  V->offd = vec("sggx_offdiag");
  V->albedo = vec("albedo");
  V->specular = vec("specular_albedo");
  if (V->density->activeVoxelCount() > 0) {
    V->box = V->density->evalActiveVoxelBoundingBox();
    V->empty = false;
  }
  return V;
}

// Walks the voxels along the ray o + t d (d unit, world), t in [t0, t1]; calls f(ta, tb, coord) for
// each non-empty voxel segment in order; f returns false to stop. Cell of voxel c = [c − ½, c + ½]
// in index space. Returns the voxel steps taken.
template <class F>
uint64_t walkVolume(const VolumeScene& V, VolumeAcc& A, const V3& o, const V3& d, double t0, double t1, F&& f) {
  if (V.empty || !(t1 > t0)) return 0;
  const openvdb::Vec3d oi = V.xf->worldToIndex(openvdb::Vec3d(o[0], o[1], o[2])) + openvdb::Vec3d(0.5);
  const openvdb::Vec3d di = V.xf->worldToIndex(openvdb::Vec3d(o[0] + d[0], o[1] + d[1], o[2] + d[2])) + openvdb::Vec3d(0.5) - oi;
  // Clip to the active box [min, max + 1].
  double ta = t0, tb = t1;
  for (int k = 0; k < 3; ++k) {
    const double lo = V.box.min()[k], hi = V.box.max()[k] + 1.0;
    if (di[k] == 0.0) {
      if (oi[k] < lo || oi[k] >= hi) return 0;
      continue;
    }
    double a = (lo - oi[k]) / di[k], b = (hi - oi[k]) / di[k];
    if (a > b) std::swap(a, b);
    ta = std::max(ta, a);
    tb = std::min(tb, b);
  }
  if (!(tb > ta)) return 0;
  uint64_t steps = 0;
  double t = ta;
  int step[3];
  double tDelta[3];
  for (int k = 0; k < 3; ++k) {
    step[k] = di[k] > 0 ? 1 : (di[k] < 0 ? -1 : 0);
    tDelta[k] = di[k] != 0 ? std::abs(1.0 / di[k]) : std::numeric_limits<double>::infinity();
  }
  while (t < tb) {
    // (Re)initialise the cell at t (slightly inside, to decide the cell robustly).
    const double tm = std::min(t + 1e-9 * std::max(1.0, std::abs(t)), 0.5 * (t + tb));
    openvdb::Coord c;
    double tMax[3];
    for (int k = 0; k < 3; ++k) {
      const double p = oi[k] + di[k] * tm;
      int ck = int(std::floor(p));
      ck = std::clamp(ck, V.box.min()[k], V.box.max()[k]);
      c[k] = ck;
      if (step[k] > 0) tMax[k] = (double(ck + 1) - oi[k]) / di[k];
      else if (step[k] < 0) tMax[k] = (double(ck) - oi[k]) / di[k];
      else tMax[k] = std::numeric_limits<double>::infinity();
    }
    bool restart = false;
    while (t < tb && !restart) {
      ++steps;
      const auto* leaf = A.d.probeConstLeaf(c);
      if (!leaf) {
        // Empty 8³ block (unless a constant active tile: check the value): skip to its exit.
        if (!(A.d.getValue(c) > 0.f)) {
          double texit = tb;
          for (int k = 0; k < 3; ++k) {
            if (step[k] == 0) continue;
            const int b0 = c[k] & ~7;
            const double bound = step[k] > 0 ? double(b0 + 8) : double(b0);
            texit = std::min(texit, (bound - oi[k]) / di[k]);
          }
          t = std::max(texit, t + 1e-9 * std::max(1.0, std::abs(t)));
          restart = true;
          break;
        }
      }
      const int axis = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
      const double tn = std::min(tMax[axis], tb);
      if (tn > t) {
        if (!f(t, tn, c)) return steps;
      }
      t = tn;
      c[axis] += step[axis];
      tMax[axis] += tDelta[axis];
      if (c[axis] < V.box.min()[axis] || c[axis] > V.box.max()[axis]) return steps;
    }
  }
  return steps;
}

// ---------------------------------------------------------------------------------------------

struct Renderer {
  const MeshScene* M = nullptr;
  const VolumeScene* V = nullptr;
  RenderOptions opt;
  V3 sun;
  double tFar = 1e30;

  // Mesh visibility toward the sun from p (offset already applied). True if unoccluded.
  bool meshVisible(const V3& p, uint64_t key, alpha::PerThread* thr) const {
    if (!M) return true;
    RayCtx ctx;
    rtcInitIntersectContext(&ctx.base);
    ctx.key = key;
    ctx.thr = thr;
    ctx.scene = M;
    RTCRay r;
    r.org_x = float(p[0]); r.org_y = float(p[1]); r.org_z = float(p[2]);
    r.dir_x = float(sun[0]); r.dir_y = float(sun[1]); r.dir_z = float(sun[2]);
    r.tnear = 0.f;
    r.tfar = std::numeric_limits<float>::infinity();
    r.mask = 0xffffffff;
    r.flags = 0;
    r.time = 0;
    rtcOccluded1(M->scene, &ctx.base, &r);
    return r.tfar >= 0.f;
  }

  double volumeTransmittance(VolumeAcc* A, const V3& p, uint64_t& steps) const {
    if (!V || !A) return 1.0;
    double tau = 0;
    steps += walkVolume(*V, *A, p, sun, 0.0, tFar, [&](double a, double b, const openvdb::Coord& c) {
      const float rho = A->d.getValue(c);
      if (rho > 0.f) {
        const S6 S = A->sggx(c);
        tau += double(rho) * sggxSigma(S, sun.data()) * (b - a);
      }
      return tau < 14.0;
    });
    return std::exp(-tau);
  }

  struct Sample {
    double alpha = 0;
    double rgb[3] = {0, 0, 0};
  };

  Sample trace(const V3& o, const V3& d, uint64_t key, alpha::PerThread* thr, VolumeAcc* A,
               RenderStats& st) const {
    Sample out;
    // 1. Mesh.
    double tHit = tFar;
    int face = -1;
    if (M) {
      RayCtx ctx;
      rtcInitIntersectContext(&ctx.base);
      ctx.key = hashKey(key, kAlphaPrimary);
      ctx.thr = thr;
      ctx.scene = M;
      RTCRayHit rh;
      rh.ray.org_x = float(o[0]); rh.ray.org_y = float(o[1]); rh.ray.org_z = float(o[2]);
      rh.ray.dir_x = float(d[0]); rh.ray.dir_y = float(d[1]); rh.ray.dir_z = float(d[2]);
      rh.ray.tnear = 0.f;
      rh.ray.tfar = std::numeric_limits<float>::infinity();
      rh.ray.mask = 0xffffffff;
      rh.ray.flags = 0;
      rh.ray.time = 0;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(M->scene, &ctx.base, &rh);
      if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
        tHit = rh.ray.tfar;
        face = int(rh.hit.geomID == M->opaqueGeom ? M->opaqueFace[rh.hit.primID] : M->partial[rh.hit.primID].face);
      }
    }
    // 2. Volume up to the hit: transmittance (exact), sky term (exact), and the total optical depth.
    double tau = 0;
    double skyVol[3] = {0, 0, 0};
    if (V && A) {
      st.voxelSteps += walkVolume(*V, *A, o, d, 0.0, tHit, [&](double a, double b, const openvdb::Coord& c) {
        const float rho = A->d.getValue(c);
        if (rho > 0.f) {
          const S6 S = A->sggx(c);
          const double dt = double(rho) * sggxSigma(S, d.data()) * (b - a);
          if (opt.shading && dt > 0) {
            const double w = std::exp(-tau) * -std::expm1(-dt);
            openvdb::Vec3s al = A->a ? A->a->getValue(c) : openvdb::Vec3s(0.8f);
            openvdb::Vec3s sp = A->s ? A->s->getValue(c) : openvdb::Vec3s(0.f);
            for (int k = 0; k < 3; ++k) skyVol[k] += w * (double(al[k]) + double(sp[k])) * opt.skyRadiance;
          }
          tau += dt;
        }
        return tau < 14.0;  // T < 1e-6
      });
    }
    const double Tv = tau < 14.0 ? std::exp(-tau) : 0.0;
    out.alpha = face >= 0 ? 1.0 : 1.0 - Tv;
    if (!opt.shading) return out;
    double rgb[3] = {skyVol[0], skyVol[1], skyVol[2]};
    const double wo[3] = {-d[0], -d[1], -d[2]};
    // 3. Volume single scattering toward the sun at one point chosen ∝ extinction.
    if (V && A && tau > 0) {
      const double Ttot = std::exp(-std::min(tau, 700.0));
      const double u = uniform01(hashKey(key, kScatter));
      const double target = -std::log1p(-u * (1.0 - Ttot));  // in [0, tau)
      double acc = 0;
      bool found = false;
      V3 xs{};
      openvdb::Coord cs;
      walkVolume(*V, *A, o, d, 0.0, tHit, [&](double a, double b, const openvdb::Coord& c) {
        const float rho = A->d.getValue(c);
        if (!(rho > 0.f)) return true;
        const double sig = double(rho) * sggxSigma(A->sggx(c), d.data());
        const double dt = sig * (b - a);
        if (acc + dt >= target && sig > 0) {
          const double ts = a + (target - acc) / sig;
          xs = {o[0] + d[0] * ts, o[1] + d[1] * ts, o[2] + d[2] * ts};
          cs = c;
          found = true;
          return false;
        }
        acc += dt;
        return true;
      });
      if (found) {
        const S6 S = A->sggx(cs);
        const double sigo = sggxSigma(S, wo);
        openvdb::Vec3s al = A->a ? A->a->getValue(cs) : openvdb::Vec3s(0.8f);
        openvdb::Vec3s sp = A->s ? A->s->getValue(cs) : openvdb::Vec3s(0.f);
        // Diffuse SGGX phase (stochastic evaluation with one visible normal from wo).
        double m[3];
        sggxSampleVisibleNormal(S, wo, uniform01(hashKey(key, kVndf)), uniform01(hashKey(key, kVndf + 100)), m);
        const double fd = std::max(0.0, dot3(sun.data(), m)) / M_PI;
        double fs = 0;
        if (A->s && sigo > 0) {
          double h[3] = {wo[0] + sun[0], wo[1] + sun[1], wo[2] + sun[2]};
          const double hl = std::sqrt(dot3(h, h));
          if (hl > 1e-12) {
            for (double& x : h) x /= hl;
            fs = sggxD(S, h) / (4.0 * sigo);
          }
        }
        if (fd > 0 || fs > 0) {
          ++st.shadowRays;
          double vis = meshVisible(xs, hashKey(key, kAlphaShadowVol), thr) ? 1.0 : 0.0;
          if (vis > 0) vis *= volumeTransmittance(A, xs, st.voxelSteps);
          const double w = (1.0 - Ttot) * opt.sunIrradiance * vis;
          for (int k = 0; k < 3; ++k) rgb[k] += w * (double(al[k]) * fd + double(sp[k]) * fs);
        }
      }
    }
    // 4. Surface.
    if (face >= 0 && Tv > 0) {
      const auto& nf = M->normal[face];
      double n[3] = {nf[0], nf[1], nf[2]};
      double nv = dot3(n, wo);
      if (nv < 0) {
        for (double& x : n) x = -x;
        nv = -nv;
      }
      const auto& ad = M->albedo[face];
      const auto& as = M->specular[face];
      const bool spec = as[0] > 0 || as[1] > 0 || as[2] > 0;
      const double nl = dot3(n, sun.data());
      double diffSun = 0, specSun = 0;
      if (nl > 0) {
        const V3 p{o[0] + d[0] * tHit, o[1] + d[1] * tHit, o[2] + d[2] * tHit};
        const double off = 1e-4 * std::max({1.0, std::abs(p[0]), std::abs(p[1]), std::abs(p[2])});
        const V3 ps{p[0] + n[0] * off, p[1] + n[1] * off, p[2] + n[2] * off};
        ++st.shadowRays;
        double vis = meshVisible(ps, hashKey(key, kAlphaShadowSurf), thr) ? 1.0 : 0.0;
        if (vis > 0) vis *= volumeTransmittance(A, ps, st.voxelSteps);
        diffSun = opt.sunIrradiance * vis * nl / M_PI;
        if (spec && vis > 0) {
          double h[3] = {wo[0] + sun[0], wo[1] + sun[1], wo[2] + sun[2]};
          const double hl = std::sqrt(dot3(h, h));
          const S6& S = M->sggx[face];
          const double sn = sggxSigma(S, n);
          if (hl > 1e-12 && sn > 0) {
            for (double& x : h) x /= hl;
            specSun = opt.sunIrradiance * vis * sggxD(S, h) / (4.0 * sn * std::max(nv, 0.05));
          }
        }
      }
      for (int k = 0; k < 3; ++k)
        rgb[k] += Tv * (double(ad[k]) * (diffSun + opt.skyRadiance) + (spec ? double(as[k]) * (specSun + opt.skyRadiance) : 0.0));
    }
    for (int k = 0; k < 3; ++k) out.rgb[k] = rgb[k];
    return out;
  }
};

}  // namespace

// ---------------------------------------------------------------------------------------------

std::vector<Camera> makeCameras(const V3& lo, const V3& hi, const CameraOptions& opt) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]) || hi[k] < lo[k])
      throw ParamError("frame", "invalid frame box");
  if (opt.upAxis < 0 || opt.upAxis > 2) throw ParamError("up_axis", "must be x, y or z");
  V3 up{0, 0, 0};
  up[opt.upAxis] = 1;
  // Two horizontal axes (right-handed with up).
  V3 h1{0, 0, 0}, h2;
  h1[(opt.upAxis + 2) % 3] = 1;   // y-up: z; z-up: y; x-up: z... (any horizontal)
  h2 = cross(up, h1);
  std::vector<V3> dirs;
  if (opt.views == Views::Orbit) {
    for (int i = 0; i < 8; ++i) {
      const double a = i * M_PI / 4.0;
      // Camera at azimuth a looks toward the centre.
      dirs.push_back(normalize({-(std::cos(a) * h1[0] + std::sin(a) * h2[0]), -(std::cos(a) * h1[1] + std::sin(a) * h2[1]),
                                -(std::cos(a) * h1[2] + std::sin(a) * h2[2])}));
    }
    for (double a : {M_PI / 8.0, M_PI + M_PI / 8.0}) {
      const double e = M_PI / 3.0;  // 60° above the horizon
      V3 pos;
      for (int k = 0; k < 3; ++k) pos[k] = std::cos(e) * (std::cos(a) * h1[k] + std::sin(a) * h2[k]) + std::sin(e) * up[k];
      dirs.push_back(normalize({-pos[0], -pos[1], -pos[2]}));
    }
  } else {
    for (int k = 0; k < 3; ++k)
      for (int s : {-1, 1}) {
        V3 d{0, 0, 0};
        d[k] = s;
        dirs.push_back(d);
      }
  }
  std::vector<Camera> cams;
  double maxExt = 0;
  const V3 ext{hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
  std::vector<std::pair<double, double>> extents;
  for (const V3& d : dirs) {
    Camera c;
    c.dir = d;
    V3 ref = up;
    if (std::abs(d[0] * up[0] + d[1] * up[1] + d[2] * up[2]) > 0.999) ref = h1;  // looking along the up axis
    c.right = normalize(cross(d, ref));
    c.up = cross(c.right, d);
    c.center = {0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
    double er = 0, eu = 0;
    for (int k = 0; k < 3; ++k) {
      er += std::abs(c.right[k]) * ext[k];
      eu += std::abs(c.up[k]) * ext[k];
    }
    extents.push_back({er, eu});
    maxExt = std::max({maxExt, er, eu});
    cams.push_back(c);
  }
  double ps = opt.pixelSize;
  if (!(ps > 0)) {
    const int inner = opt.imageSize - 2 * opt.margin;
    if (inner < 1) throw ParamError("image_size", "must exceed twice the margin");
    ps = maxExt > 0 ? maxExt / inner : 1.0;
  }
  for (size_t i = 0; i < cams.size(); ++i) {
    Camera& c = cams[i];
    c.pixelSize = ps;
    const double w = std::ceil(extents[i].first / ps - 1e-9), h = std::ceil(extents[i].second / ps - 1e-9);
    if (w + 2 * opt.margin > opt.maxImageSide || h + 2 * opt.margin > opt.maxImageSide)
      throw ParamError("pixel_size", "pixel size " + std::to_string(ps) + " gives a " + std::to_string(int64_t(w)) + "x" +
                                         std::to_string(int64_t(h)) + " image, above the " +
                                         std::to_string(opt.maxImageSide) + "-pixel limit");
    c.width = std::max(1, int(w)) + 2 * opt.margin;
    c.height = std::max(1, int(h)) + 2 * opt.margin;
  }
  return cams;
}

bool sceneBounds(const Mesh* mesh, const Volume* volume, V3& lo, V3& hi) {
  bool any = false;
  lo = {1e300, 1e300, 1e300};
  hi = {-1e300, -1e300, -1e300};
  auto addPt = [&](double x, double y, double z) {
    lo = {std::min(lo[0], x), std::min(lo[1], y), std::min(lo[2], z)};
    hi = {std::max(hi[0], x), std::max(hi[1], y), std::max(hi[2], z)};
    any = true;
  };
  if (mesh && mesh->vertexCount() > 0) {
    auto [a, b] = mesh->bounds();
    addPt(a[0], a[1], a[2]);
    addPt(b[0], b[1], b[2]);
  }
  if (volume) {
    auto g = volume->find("density");
    if (g && g->activeVoxelCount() > 0) {
      auto box = g->evalActiveVoxelBoundingBox();
      for (int i = 0; i < 8; ++i) {
        openvdb::Vec3d p((i & 1) ? box.max()[0] + 0.5 : box.min()[0] - 0.5, (i & 2) ? box.max()[1] + 0.5 : box.min()[1] - 0.5,
                         (i & 4) ? box.max()[2] + 0.5 : box.min()[2] - 0.5);
        auto w = g->transform().indexToWorld(p);
        addPt(w[0], w[1], w[2]);
      }
    }
  }
  return any;
}

std::vector<std::string> alphaTextureFiles(const Mesh& m) { return alpha::alphaTextureFiles(m); }

RenderImages renderScene(const Mesh* mesh, const Volume* volume, const std::vector<Camera>& cams,
                         const RenderOptions& opt, Interrupter& intr, RenderStats* statsOut) {
  if (opt.spp < 1) throw ParamError("spp", "must be >= 1");
  ensureOpenVdbInitialized();
  std::unique_ptr<MeshScene> ms;
  std::unique_ptr<VolumeScene> vs;
  if (mesh && mesh->faceCount() > 0) ms = buildMeshScene(*mesh, opt.alpha);
  if (volume) vs = buildVolumeScene(*volume);
  Renderer R;
  R.M = ms.get();
  R.V = vs && !vs->empty ? vs.get() : nullptr;
  R.opt = opt;
  R.sun = normalize(opt.sunDirection);
  if (R.sun == V3{0, 0, 0}) throw ParamError("sun_direction", "must be non-zero");
  const int n = int(std::ceil(std::sqrt(double(opt.spp)) - 1e-9));
  const int spp = n * n;

  RenderImages out;
  out.cameras = cams;
  out.colorSpace = mesh && !mesh->colorSpace.empty() ? mesh->colorSpace
                   : volume && volume->metadata.contains("color_space") && volume->metadata["color_space"].is_string()
                       ? volume->metadata["color_space"].get<std::string>()
                       : std::string("lin_rec709");
  RenderStats total;
  uint64_t totalPixels = 0, donePixels = 0;
  for (const Camera& c : cams) totalPixels += uint64_t(c.width) * c.height;
  for (size_t ci = 0; ci < cams.size(); ++ci) {
    const Camera& cam = cams[ci];
    if (cam.width < 1 || cam.height < 1 || !(cam.pixelSize > 0)) throw ParamError("pixel_size", "invalid camera");
    const V3 d = normalize(cam.dir);
    // Ray origins on a plane behind the scene: far enough to start outside any geometry.
    double reach = 0;
    if (mesh || volume) {
      V3 lo, hi;
      if (sceneBounds(mesh, volume, lo, hi)) {
        for (int k = 0; k < 3; ++k)
          reach = std::max({reach, std::abs(lo[k] - cam.center[k]), std::abs(hi[k] - cam.center[k])});
      }
    }
    reach = 2.0 * std::sqrt(3.0) * reach + cam.pixelSize;
    Image cov, sh;
    cov.width = sh.width = cam.width;
    cov.height = sh.height = cam.height;
    cov.channels = 1;
    cov.channelNames = {"A"};
    sh.channels = 4;
    sh.channelNames = {"R", "G", "B", "A"};
    cov.colorSpace = sh.colorSpace = out.colorSpace;
    cov.pixels.assign(size_t(cam.width) * cam.height, 0.f);
    sh.pixels.assign(size_t(cam.width) * cam.height * 4, 0.f);
    std::vector<RenderStats> rowStats(cam.height);
    const int chunk = std::max(1, int(16384 / std::max(1, cam.width * spp / 16)));
    for (int y0 = 0; y0 < cam.height; y0 += chunk) {
      const int y1 = std::min(cam.height, y0 + chunk);
      tbb::parallel_for(tbb::blocked_range<int>(y0, y1, 1), [&](const tbb::blocked_range<int>& r) {
        alpha::PerThread* thr = alpha::perThread();
        std::unique_ptr<VolumeAcc> acc;
        if (R.V) acc = std::make_unique<VolumeAcc>(*R.V);
        for (int y = r.begin(); y < r.end(); ++y) {
          RenderStats& st = rowStats[y];
          for (int x = 0; x < cam.width; ++x) {
            const uint64_t pixKey = hashKey(hashKey(hashKey(opt.seed, ci), uint64_t(y) * cam.width + x), 0x5eed);
            double a = 0, rgb[3] = {0, 0, 0};
            for (int s = 0; s < spp; ++s) {
              const uint64_t key = hashKey(pixKey, s);
              const double jx = (s % n + uniform01(hashKey(key, kJitter))) / n;
              const double jy = (s / n + uniform01(hashKey(key, kJitter + 1000))) / n;
              const double px = (x + jx - 0.5 * cam.width) * cam.pixelSize;
              const double py = (0.5 * cam.height - y - jy) * cam.pixelSize;
              V3 o;
              for (int k = 0; k < 3; ++k) o[k] = cam.center[k] + cam.right[k] * px + cam.up[k] * py - d[k] * reach;
              Renderer::Sample smp = R.trace(o, d, key, thr, acc.get(), st);
              ++st.primaryRays;
              a += smp.alpha;
              for (int k = 0; k < 3; ++k) rgb[k] += smp.rgb[k];
            }
            const size_t pi = size_t(y) * cam.width + x;
            cov.pixels[pi] = float(a / spp);
            for (int k = 0; k < 3; ++k) sh.pixels[pi * 4 + k] = float(rgb[k] / spp);
            sh.pixels[pi * 4 + 3] = float(a / spp);
          }
        }
      });
      if (ms && ms->maps && ms->maps->failed()) throw InputError(ms->maps->firstError());
      donePixels += uint64_t(y1 - y0) * cam.width;
      intr.checkpoint(float(double(donePixels) / double(std::max<uint64_t>(1, totalPixels))));
    }
    for (const auto& s : rowStats) {
      total.primaryRays += s.primaryRays;
      total.shadowRays += s.shadowRays;
      total.voxelSteps += s.voxelSteps;
    }
    out.coverage.push_back(std::move(cov));
    out.shaded.push_back(std::move(sh));
  }
  out.info = {{"spp", spp},
              {"seed", opt.seed},
              {"alpha", opt.alpha == AlphaSource::Textures ? "textures" : "faces"},
              {"sun_direction", {R.sun[0], R.sun[1], R.sun[2]}},
              {"sun_irradiance", opt.sunIrradiance},
              {"sky_radiance", opt.skyRadiance},
              {"primary_rays", total.primaryRays},
              {"shadow_rays", total.shadowRays},
              {"voxel_steps", total.voxelSteps},
              {"mesh_faces", mesh ? mesh->faceCount() : 0},
              {"volume_voxels", volume ? volume->voxelCount() : 0}};
  if (statsOut) *statsOut = total;
  return out;
}

// ---------------------------------------------------------------------------------------------
// Value type.

namespace {
void writeImage(const Image& im, ByteWriter& w) { serializeImage(im, w); }
}  // namespace

void serializeRenderImages(const RenderImages& r, ByteWriter& w) {
  w.u32(1);
  w.u64(r.cameras.size());
  for (const Camera& c : r.cameras) {
    for (const V3* v : {&c.center, &c.dir, &c.right, &c.up})
      for (double x : *v) w.f64(x);
    w.f64(c.pixelSize);
    w.i64(c.width);
    w.i64(c.height);
  }
  if (r.coverage.size() != r.cameras.size() || r.shaded.size() != r.cameras.size())
    throw ComputeError("RenderImages: image count differs from the camera count");
  for (size_t i = 0; i < r.cameras.size(); ++i) {
    writeImage(r.coverage[i], w);
    writeImage(r.shaded[i], w);
  }
  w.str(r.colorSpace);
  w.str(r.info.dump());
}

std::shared_ptr<const RenderImages> deserializeRenderImages(ByteReader& rd) {
  auto r = std::make_shared<RenderImages>();
  if (rd.u32() != 1) throw std::runtime_error("Renders: unknown version");
  const uint64_t n = rd.u64();
  if (n > 100000) throw std::runtime_error("Renders: corrupt camera count");
  for (uint64_t i = 0; i < n; ++i) {
    Camera c;
    for (V3* v : {&c.center, &c.dir, &c.right, &c.up})
      for (double& x : *v) x = rd.f64();
    c.pixelSize = rd.f64();
    const int64_t wd = rd.i64(), ht = rd.i64();
    if (wd < 1 || ht < 1 || wd > 1 << 20 || ht > 1 << 20) throw std::runtime_error("Renders: corrupt image size");
    c.width = int(wd);
    c.height = int(ht);
    r->cameras.push_back(c);
  }
  for (uint64_t i = 0; i < n; ++i) {
    auto a = deserializeImage(rd);
    auto b = deserializeImage(rd);
    const Camera& c = r->cameras[i];
    if (a->width != c.width || a->height != c.height || b->width != c.width || b->height != c.height || a->channels != 1 ||
        b->channels != 4)
      throw std::runtime_error("Renders: image does not match its camera");
    r->coverage.push_back(*a);
    r->shaded.push_back(*b);
  }
  r->colorSpace = rd.str();
  r->info = nlohmann::json::parse(rd.str(), nullptr, false);
  if (r->info.is_discarded()) throw std::runtime_error("Renders: corrupt info");
  return r;
}

size_t renderImagesBytes(const RenderImages& r) {
  size_t b = sizeof(RenderImages) + r.cameras.size() * sizeof(Camera);
  for (auto& i : r.coverage) b += i.pixels.size() * sizeof(float);
  for (auto& i : r.shaded) b += i.pixels.size() * sizeof(float);
  return b;
}

void registerRenderImagesType() {
  static const bool once = [] {
    registerValueType<RenderImages>(
        "Per-camera renders: orthographic cameras, coverage images (1 channel) and shaded images (RGBA "
        "premultiplied linear), from the Render node.",
        serializeRenderImages, deserializeRenderImages, renderImagesBytes);
    return true;
  }();
  (void)once;
}

}  // namespace lodgraph::render
