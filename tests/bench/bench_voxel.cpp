// Voxelization benchmarks (paper Sec. 5.2-5.3, issue 6): raw Embree query variants on pre-generated
// Algorithm-1 rays vs the full Voxelize ray-casting path, on the same scene, voxels and rays.
//
//   lodgraph_bench --benchmark_filter=Voxel --benchmark_counters_tabular=true
//
// Scenes: oak_medium (../shared/assets) and the ~280k-triangle oak (benchAssetPath("oak_film"): LODGRAPH_BENCH_ASSETS or <source>/../bench_assets) at
// 256, 128 and 64 voxels along the bounding box's longest side. A representative subset of the
// candidate voxels (every k-th in coordinate order, at most kMaxVoxels) is traced per case; the
// counters report the full level's voxel count and the seconds the whole level would take at the
// measured rate (s_level_est), plus the measured candidate + BVH setup time.
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <memory>

#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include "io/ReadMesh.hpp"
#include "voxel/Voxelize.hpp"
#include "voxel/density_fit.hpp"
#include "lodgraph/data/volume.hpp"
#include "voxel/voxel_embree.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::voxel;

namespace {

constexpr size_t kMaxVoxels = 12000;
constexpr int kRays = 200;
constexpr int kSobolRays = 128;  // N_strat of tests/unit/test_voxel_sobol.cpp

struct Case {
  TriangleSoup soup;
  std::unique_ptr<VoxelScene> scene;
  std::vector<std::array<int32_t, 3>> all, subset;
  VoxelizeParams p;
  double setupSeconds = 0;  // candidates + BVH
  std::vector<RaySample> rays;  // subset.size() * kRays, generated up front
  std::vector<uint64_t> keys;
};

std::string scenePath(const std::string& name) {
  if (name == "oak_film") return lodgraph::test::benchAssetPath("oak_film/oak_film.obj");
  return lodgraph::test::assetPath("oak_medium/oak_medium.obj");
}

std::map<std::string, std::shared_ptr<Mesh>>& benchMeshes() {
  static std::map<std::string, std::shared_ptr<Mesh>> meshes;
  return meshes;
}

Case* getCase(const std::string& name, int res) {
  static std::map<std::pair<std::string, int>, std::unique_ptr<Case>> cache;
  auto key = std::make_pair(name, res);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second.get();
  std::string path = scenePath(name);
  if (!std::filesystem::exists(path)) return nullptr;
  auto& meshes = benchMeshes();
  if (!meshes.count(name)) {
    Interrupter intr;
    meshes[name] = std::make_shared<Mesh>(readMeshFile(path, io::BuildOptions{}, intr).mesh);
  }
  const Mesh& mesh = *meshes[name];
  auto c = std::make_unique<Case>();
  c->soup = buildVoxelSoup(mesh, VoxelFaceSelection::All, nullptr, nullptr);
  auto [lo, hi] = mesh.bounds();
  double ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  c->p.voxelSize = ext / res;
  c->p.rays = kRays;
  Interrupter intr;
  auto t0 = std::chrono::steady_clock::now();
  c->all = candidateVoxels(c->soup, c->p.voxelSize, c->p.origin, Sampling::Random, intr);
  c->scene = std::make_unique<VoxelScene>(c->soup);
  c->setupSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  size_t step = std::max<size_t>(1, c->all.size() / kMaxVoxels);
  for (size_t i = 0; i < c->all.size(); i += step) c->subset.push_back(c->all[i]);
  for (auto& v : c->subset) {
    uint64_t k = voxelKey(v, c->p.seed);
    c->keys.push_back(k);
    auto centre = voxelCentre(v, c->p.origin, c->p.voxelSize);
    for (int j = 0; j < kRays; ++j) c->rays.push_back(sampleRay(k, uint32_t(j), centre, c->p.voxelSize, Sampling::Random));
  }
  Case* raw = c.get();
  cache[key] = std::move(c);
  return raw;
}

// Process CPU seconds (all threads): rays per CPU-second is robust to other load on a shared machine.
double cpuSeconds() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

inline void fillRay(RTCRay& r, const RaySample& s, uint32_t id) {
  r.org_x = s.org[0]; r.org_y = s.org[1]; r.org_z = s.org[2];
  r.dir_x = s.dir[0]; r.dir_y = s.dir[1]; r.dir_z = s.dir[2];
  r.tnear = 0.f; r.tfar = s.tfar; r.time = 0.f; r.mask = 0xFFFFFFFFu; r.id = id; r.flags = 0;
}

enum Variant { kIntersect1, kOccluded1, kOccludedThenIntersect1, kIntersect8, kIntersect16, kIntersect1M, kOccluded1M };
const char* variantName(int v) {
  static const char* n[] = {"intersect1", "occluded1", "occluded1+intersect1_on_hits", "intersect8", "intersect16",
                            "intersect1M", "occluded1M"};
  return n[v];
}

template <int N, class RayHitN>
void packet(RTCScene scene, AlphaContext& ctx, const RaySample* rs, int n, uint32_t base, size_t& hits) {
  for (int j0 = 0; j0 < n; j0 += N) {
    alignas(64) RayHitN rh;
    alignas(64) int valid[N];
    for (int l = 0; l < N; ++l) {
      int j = j0 + l;
      valid[l] = j < n ? -1 : 0;
      const RaySample& s = rs[std::min(j, n - 1)];
      rh.ray.org_x[l] = s.org[0]; rh.ray.org_y[l] = s.org[1]; rh.ray.org_z[l] = s.org[2];
      rh.ray.dir_x[l] = s.dir[0]; rh.ray.dir_y[l] = s.dir[1]; rh.ray.dir_z[l] = s.dir[2];
      rh.ray.tnear[l] = 0.f; rh.ray.tfar[l] = s.tfar; rh.ray.time[l] = 0.f; rh.ray.mask[l] = 0xFFFFFFFFu;
      rh.ray.id[l] = base + uint32_t(j); rh.ray.flags[l] = 0;
      rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID; rh.hit.instID[0][l] = RTC_INVALID_GEOMETRY_ID;
    }
    if constexpr (N == 8) rtcIntersect8(valid, scene, &ctx.base, &rh);
    else rtcIntersect16(valid, scene, &ctx.base, &rh);
    for (int l = 0; l < N; ++l) hits += valid[l] && rh.hit.geomID[l] != RTC_INVALID_GEOMETRY_ID;
  }
}

// Raw Embree: rays generated up front, trace only; parallel over voxels like the node.
void BM_VoxelRawEmbree(benchmark::State& state, std::string name, int res, int variant) {
  Case* c = getCase(name, res);
  if (!c) {
    state.SkipWithError(("missing asset " + scenePath(name)).c_str());
    return;
  }
  RTCScene scene = c->scene->scene();
  size_t totalHits = 0;
  double cpu0 = cpuSeconds();
  int iters = 0;
  for (auto _ : state) {
    ++iters;
    std::vector<size_t> hitsPer(c->subset.size());
    tbb::parallel_for(size_t(0), c->subset.size(), [&](size_t v) {
      AlphaContext ctx;
      rtcInitIntersectContext(&ctx.base);
      ctx.key = c->keys[v];
      const RaySample* rs = &c->rays[v * kRays];
      size_t hits = 0;
      if (variant == kIntersect1 || variant == kOccluded1 || variant == kOccludedThenIntersect1) {
        for (int j = 0; j < kRays; ++j) {
          if (variant != kIntersect1) {
            RTCRay r;
            fillRay(r, rs[j], uint32_t(j));
            rtcOccluded1(scene, &ctx.base, &r);
            if (!(r.tfar < 0.f)) continue;
            if (variant == kOccluded1) {
              ++hits;
              continue;
            }
          }
          RTCRayHit rh;
          fillRay(rh.ray, rs[j], uint32_t(j));
          rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          rtcIntersect1(scene, &ctx.base, &rh);
          hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
      } else if (variant == kIntersect8) {
        packet<8, RTCRayHit8>(scene, ctx, rs, kRays, 0, hits);
      } else if (variant == kIntersect16) {
        packet<16, RTCRayHit16>(scene, ctx, rs, kRays, 0, hits);
      } else if (variant == kIntersect1M) {
        RTCRayHit rh[kRays];
        for (int j = 0; j < kRays; ++j) {
          fillRay(rh[j].ray, rs[j], uint32_t(j));
          rh[j].hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rh[j].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        }
        ctx.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        rtcIntersect1M(scene, &ctx.base, rh, kRays, sizeof(RTCRayHit));
        for (int j = 0; j < kRays; ++j) hits += rh[j].hit.geomID != RTC_INVALID_GEOMETRY_ID;
      } else if (variant == kOccluded1M) {
        RTCRay r[kRays];
        for (int j = 0; j < kRays; ++j) fillRay(r[j], rs[j], uint32_t(j));
        ctx.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        rtcOccluded1M(scene, &ctx.base, r, kRays, sizeof(RTCRay));
        for (int j = 0; j < kRays; ++j) hits += r[j].tfar < 0.f;
      }
      hitsPer[v] = hits;
    });
    totalHits = 0;
    for (size_t h : hitsPer) totalHits += h;
    benchmark::DoNotOptimize(totalHits);
  }
  double rays = double(c->subset.size()) * kRays;
  int threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  state.counters["voxels_level"] = double(c->all.size());
  state.counters["voxels_traced"] = double(c->subset.size());
  state.counters["rays_level"] = double(c->all.size()) * kRays;
  state.counters["Pocc_mean"] = double(totalHits) / rays;
  state.counters["Mrays_cpu_s"] = rays * iters * 1e-6 / (cpuSeconds() - cpu0);
  state.counters["Mrays_s_core"] = benchmark::Counter(rays * 1e-6 / threads, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = threads;
  state.SetLabel(std::string(variantName(variant)) + " " + name + "@" + std::to_string(res));
}

// The Voxelize node's ray-casting path (ray generation + trace + histograms + record assembly) on the
// same scene and voxels.
void BM_VoxelizeNodePath(benchmark::State& state, std::string name, int res, TraceMode trace, int attributeHits,
                         Sampling sampling, int nRays) {
  Case* c = getCase(name, res);
  if (!c) {
    state.SkipWithError(("missing asset " + scenePath(name)).c_str());
    return;
  }
  Interrupter intr;
  size_t nonEmpty = 0;
  double elapsed = 0;
  int iters = 0;
  double cpu0 = cpuSeconds();
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    VoxelizeParams p = c->p;
    p.trace = trace;
    p.attributeHits = attributeHits;
    p.sampling = sampling;
    p.rays = nRays;
    auto h = castVoxels(*c->scene, c->soup, c->subset, p, intr);
    elapsed += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++iters;
    nonEmpty = h.voxelCount();
    benchmark::DoNotOptimize(h.faces.data());
  }
  double rays = double(c->subset.size()) * nRays;
  int threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  state.counters["voxels_level"] = double(c->all.size());
  state.counters["voxels_traced"] = double(c->subset.size());
  state.counters["nonempty_frac"] = double(nonEmpty) / double(c->subset.size());
  state.counters["rays_level"] = double(c->all.size()) * nRays;
  state.counters["setup_s"] = c->setupSeconds;
  state.counters["Mrays_cpu_s"] = rays * iters * 1e-6 / (cpuSeconds() - cpu0);
  state.counters["s_level_cpu"] = double(c->all.size()) * nRays / (rays * iters / (cpuSeconds() - cpu0));
  state.counters["Mrays_s_core"] = benchmark::Counter(rays * 1e-6 / threads, benchmark::Counter::kIsIterationInvariantRate);
  // Seconds for the whole level's ray casting at this rate (+ setup_s for candidates and BVH).
  state.counters["s_level_est"] = elapsed / std::max(iters, 1) * double(c->all.size()) / double(c->subset.size());
  state.counters["threads"] = threads;
  state.SetLabel(std::string(trace == TraceMode::Packet16    ? "intersect16 "
                             : trace == TraceMode::Intersect ? "intersect1 "
                                                             : "occluded1+intersect1 ") +
                 (attributeHits ? "attr" + std::to_string(attributeHits) + " " : std::string()) +
                 (sampling == Sampling::Sobol ? "sobol" + std::to_string(nRays) + " " : std::string()) + name + "@" +
                 std::to_string(res));
}

// The whole level through voxelize() (candidates + BVH + ray casting), measured, not extrapolated.
// sigma < 0: the case's params (random, 200 rays, Algorithm 1's sigma); else sobol with `nRays` rays at origin_sigma = sigma
// (the chain graphs' setting is sobol 128 at sigma 0: the narrower origin support also means fewer candidate voxels).
void BM_VoxelizeFullLevel(benchmark::State& state, std::string name, int res, double sigma, int nRays) {
  std::string path = scenePath(name);
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("missing asset " + path).c_str());
    return;
  }
  Case* c = getCase(name, res);
  Interrupter intr;
  size_t voxels = 0, rays = 0;
  VoxelizeParams p = c->p;
  if (sigma >= 0) {
    p.sampling = Sampling::Sobol;
    p.rays = nRays;
    p.originSigma = sigma;
  }
  for (auto _ : state) {
    auto h = voxelize(c->soup, p, intr);
    voxels = h.voxelCount();
    rays = h.raysCast;
  }
  int threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  state.counters["voxels_nonempty"] = double(voxels);
  state.counters["rays"] = double(rays);
  state.counters["Mrays_s_core"] = benchmark::Counter(double(rays) * 1e-6 / threads, benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(name + "@" + std::to_string(res) +
                 (sigma >= 0 ? " sobol" + std::to_string(nRays) + " origin_sigma " + std::to_string(sigma).substr(0, 3) : std::string()));
}

// VoxelAggregate's replay (paper Sec. 5.2, 5.4): from a whole level's Voxelize record (default 200
// random rays, computed once outside the timing), per-voxel attribute means + SGGX normalisation +
// density fit (aggregateHits), then the OpenVDB grids (buildVolume) and their .vdb bytes, timed
// separately in the counters. No ray is cast.
void BM_VoxelAggregateReplay(benchmark::State& state, std::string name, int res) {
  Case* c = getCase(name, res);
  if (!c) {
    state.SkipWithError(("missing asset " + scenePath(name)).c_str());
    return;
  }
  static std::map<std::pair<std::string, int>, std::unique_ptr<VoxelHits>> records;
  auto key = std::make_pair(name, res);
  Interrupter intr;
  if (!records.count(key)) records[key] = std::make_unique<VoxelHits>(castVoxels(*c->scene, c->soup, c->all, c->p, intr));
  const VoxelHits& h = *records[key];
  const Mesh& mesh = *benchMeshes()[name];
  auto fa = FaceAttributes::fromMesh(mesh);
  AggregateParams ap;
  double tAgg = 0, tVol = 0, tBytes = 0;
  size_t bytes = 0;
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    auto attrs = aggregateHits(h, fa, ap, intr);
    auto t1 = std::chrono::steady_clock::now();
    auto vol = buildVolume(h, attrs, ap, mesh.colorSpace, res);
    auto t2 = std::chrono::steady_clock::now();
    bytes = volumeToVdbBytes(*vol).size();
    auto t3 = std::chrono::steady_clock::now();
    tAgg += std::chrono::duration<double>(t1 - t0).count();
    tVol += std::chrono::duration<double>(t2 - t1).count();
    tBytes += std::chrono::duration<double>(t3 - t2).count();
    benchmark::DoNotOptimize(attrs.data());
  }
  const double it = double(state.iterations());
  const double nv = double(h.voxelCount());
  int threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  state.counters["voxels"] = nv;
  state.counters["hist_entries"] = double(h.faces.size());
  state.counters["us_per_voxel_aggregate"] = tAgg / it / nv * 1e6;
  state.counters["us_per_voxel_grids"] = tVol / it / nv * 1e6;
  state.counters["us_per_voxel_vdb_bytes"] = tBytes / it / nv * 1e6;
  state.counters["Mvoxels_s"] = benchmark::Counter(nv * 1e-6, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vdb_MB"] = double(bytes) * 1e-6;
  state.counters["threads"] = threads;
  state.SetLabel(name + "@" + std::to_string(res));
}

int registerAll() {
  for (std::string name : {"oak_medium", "oak_film"})
    for (int res : {64, 128, 256}) {
      for (int v : {kIntersect1, kOccluded1, kOccludedThenIntersect1, kIntersect8, kIntersect16, kIntersect1M, kOccluded1M})
        benchmark::RegisterBenchmark(("BM_VoxelRawEmbree/" + name + "/" + std::to_string(res) + "/" + variantName(v)).c_str(),
                                     BM_VoxelRawEmbree, name, res, v)
            ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
      for (TraceMode tm : {TraceMode::Packet16, TraceMode::Intersect, TraceMode::OccludedThenIntersect})
        benchmark::RegisterBenchmark(("BM_VoxelizeNodePath/" + name + "/" + std::to_string(res) + "/" +
                                      (tm == TraceMode::Packet16    ? "intersect16"
                                       : tm == TraceMode::Intersect ? "intersect1"
                                                                    : "occluded1+intersect1"))
                                         .c_str(),
                                     BM_VoxelizeNodePath, name, res, tm, 0, Sampling::Random, kRays)
            ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
      // Pocc from occlusion of every ray, first-hit attributes from the first 16 hitting rays.
      benchmark::RegisterBenchmark(("BM_VoxelizeNodePath/" + name + "/" + std::to_string(res) + "/occluded1+intersect1_attr16").c_str(),
                                   BM_VoxelizeNodePath, name, res, TraceMode::OccludedThenIntersect, 16, Sampling::Random, kRays)
          ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
      // Sobol sampling at the ray count that matches 200 random rays' Pocc error (test_voxel_sobol.cpp).
      benchmark::RegisterBenchmark(("BM_VoxelizeNodePath/" + name + "/" + std::to_string(res) + "/intersect16_sobol" +
                                    std::to_string(kSobolRays)).c_str(),
                                   BM_VoxelizeNodePath, name, res, TraceMode::Packet16, 0, Sampling::Sobol, kSobolRays)
          ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
    }
  for (std::string name : {"oak_medium", "oak_film"})
    for (int res : {64, 128})
      benchmark::RegisterBenchmark(("BM_VoxelizeFullLevel/" + name + "/" + std::to_string(res)).c_str(), BM_VoxelizeFullLevel,
                                   name, res, -1.0, 0)
          ->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
  // Voxelize's origin_sigma side by side (Algorithm 1's 0.6 vs the chain graphs' 0), sobol 128 rays.
  for (double sigma : {0.6, 0.0})
    benchmark::RegisterBenchmark(("BM_VoxelizeFullLevel/oak_medium/128/sobol128_sigma" + std::to_string(sigma).substr(0, 3)).c_str(),
                                 BM_VoxelizeFullLevel, "oak_medium", 128, sigma, 128)
        ->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
  // (oak_film only at 64: its 128 record alone costs ~10^8 rays to build.)
  for (auto [name, res] : std::vector<std::pair<std::string, int>>{{"oak_medium", 64}, {"oak_medium", 128}, {"oak_film", 64}})
      benchmark::RegisterBenchmark(("BM_VoxelAggregateReplay/" + name + "/" + std::to_string(res)).c_str(),
                                   BM_VoxelAggregateReplay, name, res)
          ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
  return 0;
}
const int kRegisteredBenchmarks = registerAll();

}  // namespace
