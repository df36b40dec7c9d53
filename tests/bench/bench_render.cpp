// Renderer benchmarks (issue 8; paper Sec. 6.3 / Fig. 12 evaluation renders):
//   * the reference render of oak_medium (ReadMesh + BakeAttributes output, alpha maps looked up at
//     every hit) at 256×256 × 10 orbit cameras: coverage only and shaded (sun shadow rays);
//   * volume integration throughput on a synthetic sparse 128³ microflake volume (anisotropic SGGX,
//     noisy density shell), coverage only and shaded.
//
//   lodgraph_bench --benchmark_filter=Render --benchmark_counters_tabular=true
//
// Counters: Mrays_s = primary + shadow rays per wall second; Mprimary_s = camera samples per
// second; Mvoxel_steps_s = DDA voxel visits per second; per-CPU-second rates are given too (robust
// to other load on a shared machine).
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <memory>

#include "bake/bake.hpp"
#include "io/ReadMesh.hpp"
#include "render/render_core.hpp"

using namespace lodgraph;
using namespace lodgraph::render;

namespace {

double cpuSeconds() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::string oakPath() {
  const char* e = std::getenv("LODGRAPH_SHARED_DIR");
  std::string shared = e ? e : LODGRAPH_SHARED_DIR;
  return shared + "/assets/oak_medium/oak_medium.obj";
}

const Mesh* bakedOak() {
  static std::unique_ptr<Mesh> m;
  static bool tried = false;
  if (!tried) {
    tried = true;
    if (!std::filesystem::exists(oakPath())) return nullptr;
    Interrupter intr;
    Mesh read = readMeshFile(oakPath(), io::BuildOptions{}, intr).mesh;
    auto cfg = color::loadColorConfig("");
    m = std::make_unique<Mesh>(bake::bakeAttributes(read, *cfg, bake::BakeOptions{}, intr).mesh);
  }
  return m.get();
}

std::shared_ptr<Volume> syntheticVolume(int n) {
  ensureOpenVdbInitialized();
  const double h = 1.0 / n;
  auto xf = openvdb::math::Transform::createLinearTransform(h);
  xf->postTranslate(openvdb::Vec3d(0.5 * h));
  auto d = openvdb::FloatGrid::create(0.f);
  auto g = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto o = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto a = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto da = d->getAccessor();
  auto ga = g->getAccessor();
  auto oa = o->getAccessor();
  auto aa = a->getAccessor();
  uint64_t s = 12345;
  auto rnd = [&] {
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return double(s >> 11) / 9007199254740992.0;
  };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const double x = (i + 0.5) / n - 0.5, y = (j + 0.5) / n - 0.5, z = (k + 0.5) / n - 0.5;
        const double r = std::sqrt(x * x + y * y + z * z);
        if (r < 0.3 || r > 0.45 || rnd() < 0.5) continue;  // a sparse, noisy crown-like shell
        openvdb::Coord c(i, j, k);
        da.setValue(c, float(4.0 * n * rnd()));  // optical depth up to ~4 per voxel... per unit length 4n
        ga.setValue(c, openvdb::Vec3s(0.3f, 1.0f, 0.5f));
        oa.setValue(c, openvdb::Vec3s(0.1f, -0.05f, 0.2f));
        aa.setValue(c, openvdb::Vec3s(0.3f, 0.5f, 0.2f));
      }
  auto v = std::make_shared<Volume>();
  for (auto [gr, name] : std::initializer_list<std::pair<openvdb::GridBase::Ptr, const char*>>{
           {d, "density"}, {g, "sggx_diag"}, {o, "sggx_offdiag"}, {a, "albedo"}}) {
    gr->setName(name);
    gr->setTransform(xf->copy());
    v->grids.push_back(gr);
  }
  return v;
}

void report(benchmark::State& state, const RenderStats& st, double wall, double cpu, int iters) {
  const double rays = double(st.primaryRays + st.shadowRays) * iters;
  state.counters["Mrays_s"] = rays / wall * 1e-6;
  state.counters["Mprimary_s"] = double(st.primaryRays) * iters / wall * 1e-6;
  state.counters["Mrays_cpu_s"] = rays / cpu * 1e-6;
  state.counters["Mvoxel_steps_s"] = double(st.voxelSteps) * iters / wall * 1e-6;
  state.counters["primary_rays"] = double(st.primaryRays);
  state.counters["shadow_rays"] = double(st.shadowRays);
}

void BM_RenderReferenceOak(benchmark::State& state, bool shading) {
  const Mesh* m = bakedOak();
  if (!m) {
    state.SkipWithError(("missing asset " + oakPath()).c_str());
    return;
  }
  CameraOptions co;
  co.imageSize = 256;
  V3 lo, hi;
  sceneBounds(m, nullptr, lo, hi);
  auto cams = makeCameras(lo, hi, co);
  RenderOptions ro;
  ro.spp = 1;
  ro.shading = shading;
  RenderStats st;
  Interrupter intr;
  double wall = 0, cpu = 0;
  int iters = 0;
  for (auto _ : state) {
    const double c0 = cpuSeconds();
    auto t0 = std::chrono::steady_clock::now();
    auto R = renderScene(m, nullptr, cams, ro, intr, &st);
    benchmark::DoNotOptimize(R.coverage.data());
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu += cpuSeconds() - c0;
    ++iters;
  }
  report(state, st, wall, cpu, iters);
  state.counters["faces"] = double(m->faceCount());
}

void BM_RenderVolume(benchmark::State& state, bool shading) {
  static auto vol = syntheticVolume(128);
  CameraOptions co;
  co.imageSize = 256;
  auto cams = makeCameras({0, 0, 0}, {1, 1, 1}, co);
  RenderOptions ro;
  ro.spp = 1;
  ro.shading = shading;
  RenderStats st;
  Interrupter intr;
  double wall = 0, cpu = 0;
  int iters = 0;
  for (auto _ : state) {
    const double c0 = cpuSeconds();
    auto t0 = std::chrono::steady_clock::now();
    auto R = renderScene(nullptr, vol.get(), cams, ro, intr, &st);
    benchmark::DoNotOptimize(R.coverage.data());
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu += cpuSeconds() - c0;
    ++iters;
  }
  report(state, st, wall, cpu, iters);
  state.counters["voxels"] = double(vol->voxelCount());
}

}  // namespace

BENCHMARK_CAPTURE(BM_RenderReferenceOak, coverage_256x256x10_spp1, false)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderReferenceOak, shaded_256x256x10_spp1, true)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderVolume, coverage_128cube_256x256x10_spp1, false)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderVolume, shaded_128cube_256x256x10_spp1, true)->Unit(benchmark::kMillisecond)->UseRealTime();
