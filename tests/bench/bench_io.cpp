// Benchmarks of reading assets (nodes/io): the whole readMeshFile (OBJ parse, weld, build) and the weld alone,
// side by side with the exact weld (tolerance 0: one hash lookup per position) on the same positions.
// Assets: oak_medium (../shared/assets), oak_film (~280k triangles, LODGRAPH_BENCH_ASSETS or
// <source>/../bench_assets).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "io/ReadMesh.hpp"
#include "io/obj_reader.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {

std::string ioAsset(int which) {
  if (which == 0) return lodgraph::test::assetPath("oak_medium/oak_medium.obj");
  return lodgraph::test::benchAssetPath("oak_film/oak_film.obj");
}

// readMeshFile, default options (weld at 1e-6 x bounding-box diagonal). Arg: asset (0 oak_medium, 1 oak_film).
void BM_ReadMesh(benchmark::State& state) {
  const std::string path = ioAsset(int(state.range(0)));
  if (!std::filesystem::exists(path)) return state.SkipWithError(("missing asset " + path).c_str());
  state.SetLabel(std::filesystem::path(path).stem().string());
  Interrupter intr;
  size_t faces = 0;
  for (auto _ : state) {
    auto r = readMeshFile(path, io::BuildOptions{}, intr);
    faces = r.mesh.faceCount();
    benchmark::DoNotOptimize(faces);
  }
  state.counters["faces"] = double(faces);
}
BENCHMARK(BM_ReadMesh)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(0.5);

// weldPositions on the OBJ's positions: the tolerance weld (grid) vs the exact weld. Args: asset, exact (0/1).
void BM_WeldPositions(benchmark::State& state) {
  const std::string path = ioAsset(int(state.range(0)));
  if (!std::filesystem::exists(path)) return state.SkipWithError(("missing asset " + path).c_str());
  const bool exact = state.range(1) != 0;
  state.SetLabel(std::filesystem::path(path).stem().string() + (exact ? " exact (tolerance 0)" : " tolerance 1e-6 diag"));
  Interrupter intr;
  const io::MeshSoup soup = io::readObj(path, intr);
  OpenMesh::Vec3d lo = soup.positions.at(0), hi = lo;
  for (const auto& q : soup.positions) lo.minimize(q), hi.maximize(q);
  const double tol = exact ? 0.0 : 1e-6 * (hi - lo).norm();
  size_t unique = 0;
  for (auto _ : state) benchmark::DoNotOptimize(io::weldPositions(soup.positions, tol, &unique));
  state.counters["positions"] = double(soup.positions.size());
  state.counters["unique"] = double(unique);
  state.counters["s_per_position"] = benchmark::Counter(double(soup.positions.size()),
                                                        benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_WeldPositions)->ArgsProduct({{0, 1}, {0, 1}})->Unit(benchmark::kMillisecond)->MinTime(0.5);

}  // namespace
