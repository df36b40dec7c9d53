// Baking throughput (triangle-samples per second per core) on real trees. Goal ≥ 1 M samples/s/core.
// Texture preparation (decode, OCIO conversion, MIP-mapping) is content-cached and done before the
// timed loop; the loop measures the per-triangle sampling (OIIO TextureSystem lookups + SGGX).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>

#include <tbb/global_control.h>

#include "bake/bake.hpp"
#include "io/ReadMesh.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {
const Mesh* loadMesh(const std::string& path) {
  static std::map<std::string, std::unique_ptr<Mesh>> cache;
  auto it = cache.find(path);
  if (it != cache.end()) return it->second.get();
  if (!std::filesystem::exists(path)) return nullptr;
  Interrupter intr;
  auto m = std::make_unique<Mesh>(readMeshFile(path, {}, intr).mesh);
  return (cache[path] = std::move(m)).get();
}

void runBake(benchmark::State& state, const std::string& path, int maxSamples) {
  const Mesh* m = loadMesh(path);
  if (!m) {
    state.SkipWithError(("missing " + path).c_str());
    return;
  }
  const int threads = int(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  unsetenv("OCIO");
  auto cfg = color::loadColorConfig("");
  bake::BakeOptions o;
  o.maxSamples = maxSamples;
  Interrupter intr;
  uint64_t samples = bake::bakeAttributes(*m, *cfg, o, intr).samples;  // warm-up: textures prepared
  for (auto _ : state) {
    auto r = bake::bakeAttributes(*m, *cfg, o, intr);
    benchmark::DoNotOptimize(r.coverage.data());
  }
  state.counters["faces"] = double(m->faceCount());
  state.counters["samples_per_bake"] = double(samples);
  state.counters["samples_per_s_per_core"] =
      benchmark::Counter(double(samples) / threads, benchmark::Counter::kIsIterationInvariantRate);
}
}  // namespace

static void BM_BakeOakMedium(benchmark::State& state) {
  runBake(state, test::assetPath("oak_medium/oak_medium.obj"), 256);
}
static void BM_BakeOakMediumCentroidOnly(benchmark::State& state) {  // baseline: one lookup per face
  runBake(state, test::assetPath("oak_medium/oak_medium.obj"), 1);
}
static void BM_BakeOakFilm(benchmark::State& state) { runBake(state, lodgraph::test::benchAssetPath("oak_film/oak_film.obj"), 256); }
// The default cap (BakeOptions::maxSamples = 64), side by side with 256 above.
static void BM_BakeOakFilmDefaultCap(benchmark::State& state) {
  runBake(state, lodgraph::test::benchAssetPath("oak_film/oak_film.obj"), bake::BakeOptions{}.maxSamples);
}

BENCHMARK(BM_BakeOakMedium)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
BENCHMARK(BM_BakeOakMediumCentroidOnly)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
BENCHMARK(BM_BakeOakFilm)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
BENCHMARK(BM_BakeOakFilmDefaultCap)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
