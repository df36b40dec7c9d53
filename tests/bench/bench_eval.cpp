// Mesh-only evaluation baselines (issue 8): eval::meshoptToBytes (bisection over meshoptimizer's target count +
// output mesh with the per-face attribute rule), meshopt_simplify vs meshopt_simplifySloppy side by side on the
// same input and budget. Args: asset (0 oak_medium, 1 oak_film), mode (0 simplify, 1 sloppy), budget in percent of
// the input's compact bytes. Counters: us_per_tri (per input triangle), face_fraction, meshopt_calls, budget_met.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "eval/meshopt_baseline.hpp"
#include "io/ReadMesh.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {

const Mesh* evalAsset(int which, benchmark::State& state) {
  static std::map<int, std::unique_ptr<Mesh>> cache;
  auto it = cache.find(which);
  if (it != cache.end()) return it->second.get();
  std::string path;
  if (which == 0) {
    path = lodgraph::test::assetPath("oak_medium/oak_medium.obj");
  } else {
    path = lodgraph::test::benchAssetPath("oak_film/oak_film.obj");
  }
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("missing asset " + path).c_str());
    return nullptr;
  }
  Interrupter intr;
  auto m = std::make_unique<Mesh>(readMeshFile(path, io::BuildOptions{}, intr).mesh);
  return (cache[which] = std::move(m)).get();
}

void BM_MeshoptToBytes(benchmark::State& state) {
  const int which = int(state.range(0));
  const auto mode = state.range(1) ? eval::MeshoptMode::Sloppy : eval::MeshoptMode::Simplify;
  const Mesh* m = evalAsset(which, state);
  if (!m) return;
  const size_t target = size_t(double(eval::compactBytes(*m)) * double(state.range(2)) / 100.0);
  state.SetLabel(std::string(which == 0 ? "oak_medium" : "oak_film") + (state.range(1) ? " sloppy" : " simplify") +
                 " " + std::to_string(state.range(2)) + "% bytes");
  Interrupter intr;
  eval::MeshoptResult r;
  for (auto _ : state) {
    r = eval::meshoptToBytes(*m, mode, target, intr, 0.f);
    benchmark::DoNotOptimize(r.bytes);
  }
  state.counters["us_per_tri"] =
      benchmark::Counter(double(m->faceCount()) * 1e-6, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["face_fraction"] = double(r.trianglesOut) / double(m->faceCount());
  state.counters["meshopt_calls"] = r.calls;
  state.counters["budget_met"] = r.budgetMet;
}

}  // namespace

BENCHMARK(BM_MeshoptToBytes)
    ->Args({0, 0, 10})->Args({0, 1, 10})->Args({1, 0, 10})->Args({1, 1, 10})
    ->Unit(benchmark::kMillisecond)->MinTime(0.5);
