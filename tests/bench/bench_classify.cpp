// Macro-surface analysis (Loubet & Neyret 2017, Sec. 3.1 / 6.1) cost per triangle on the ~280k-triangle
// benchmark oak, at the first LoD's resolution on the unsimplified input (big neighbourhoods) and at
// coarser resolutions, on 1 and 2 threads. Paper: ~15 µs per triangle on one core (previous-LoD
// input); goal ≤ 1.5 µs per triangle per core when edges are about r/2.
//
// Resolutions: "edge2" = 2 × the mean edge length (edges ≈ r/2, the in-pipeline regime), then
// D/512, D/128, D/32, D/8 with D the bounding-box diagonal (D/512 ≈ a 512-pixel first LoD).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>

#include <ctime>

#include <tbb/global_control.h>

#include "classify/MacroSurfaces.hpp"
#include "io/mesh_soup.hpp"
#include "io/obj_reader.hpp"
#include "../unit/test_classify_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {

// Process CPU time (all threads): per-core cost that stays meaningful when other jobs share the
// cores (wall time then overstates it).
double processCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

struct BenchMesh {
  classify::MacroTopology topo;
  double diag = 0, meanEdge = 0;
  size_t faces = 0;
};

const BenchMesh* oak() {
  static std::unique_ptr<BenchMesh> m = [] {
    const std::string path = lodgraph::test::benchAssetPath("oak_film/oak_film.obj");
    if (!std::filesystem::exists(path)) return std::unique_ptr<BenchMesh>();
    Interrupter intr;
    io::MeshSoup soup = io::readObj(path, intr);
    io::BuildStats st;
    Mesh mesh = io::buildMesh(soup, io::BuildOptions{}, st, intr);
    auto b = std::make_unique<BenchMesh>();
    b->topo = classify::buildMacroTopology(mesh);
    auto [lo, hi] = mesh.bounds();
    b->diag = (hi - lo).norm();
    double sum = 0;
    for (auto e : mesh.om().edges()) sum += mesh.om().calc_edge_length(e);
    b->meanEdge = sum / double(mesh.om().n_edges());
    b->faces = mesh.faceCount();
    return b;
  }();
  return m.get();
}

// state.range(0): resolution selector (0: 2 × mean edge; k > 0: D / k); range(1): threads.
void BM_ClassifyOak(benchmark::State& state) {
  const BenchMesh* m = oak();
  if (!m) {
    state.SkipWithError(("missing " + lodgraph::test::benchAssetPath("oak_film/oak_film.obj") + " (set LODGRAPH_BENCH_ASSETS)").c_str());
    return;
  }
  const double r = state.range(0) == 0 ? 2 * m->meanEdge : m->diag / double(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(state.range(1)));
  Interrupter intr;
  classify::ClassifyResult res;
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = processCpuSeconds();
    res = classify::classifyMacroSurfaces(m->topo, r, intr);
    cpu += processCpuSeconds() - c0;
    benchmark::DoNotOptimize(res.macroFaces);
  }
  const double n = double(m->faces);
  state.counters["cpu_us_per_tri"] = 1e6 * cpu / (n * double(state.iterations()));
  state.counters["tris"] = n;
  state.counters["r"] = r;
  state.counters["r_over_edge"] = r / m->meanEdge;
  state.counters["macro_pct"] = 100.0 * double(res.macroFaces) / n;
  state.counters["visited_per_tri"] = double(res.visitedFaces) / n;
  state.counters["ns_per_visit"] = benchmark::Counter(double(res.visitedFaces) * 1e-9,
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
  state.counters["us_per_tri"] = benchmark::Counter(n * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                                                  benchmark::Counter::kInvert);
  state.counters["us_per_tri_core"] = benchmark::Counter(n * 1e-6 / double(state.range(1)),
                                                         benchmark::Counter::kIsIterationInvariantRate |
                                                             benchmark::Counter::kInvert);
}
BENCHMARK(BM_ClassifyOak)
    ->ArgNames({"res", "threads"})
    ->ArgsProduct({{0, 512, 128, 32, 8}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Big neighbourhoods: a 128×128-quad plane (32k triangles, unit cells) with r = 2, 8, 24 cells, so
// each ball covers ~25, ~400, ~3600 triangles. The cost per visited face must stay constant
// (ns_per_visit), i.e. the cost per triangle grows only with the ball's triangle count.
void BM_ClassifyPlane(benchmark::State& state) {
  static const classify::MacroTopology topo = [] {
    Mesh m = classify_test::toMesh(classify_test::gridSurface(0, 128, 0, 128, 128, 128));
    return classify::buildMacroTopology(m);
  }();
  const double r = double(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(state.range(1)));
  Interrupter intr;
  classify::ClassifyResult res;
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = processCpuSeconds();
    res = classify::classifyMacroSurfaces(topo, r, intr);
    cpu += processCpuSeconds() - c0;
    benchmark::DoNotOptimize(res.macroFaces);
  }
  const double n = double(topo.faces());
  state.counters["cpu_us_per_tri"] = 1e6 * cpu / (n * double(state.iterations()));
  state.counters["cpu_ns_per_visit"] = 1e9 * cpu / (double(res.visitedFaces) * double(state.iterations()));
  state.counters["visited_per_tri"] = double(res.visitedFaces) / n;
  state.counters["macro_pct"] = 100.0 * double(res.macroFaces) / n;
  state.counters["ns_per_visit"] = benchmark::Counter(double(res.visitedFaces) * 1e-9,
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
  state.counters["us_per_tri"] = benchmark::Counter(n * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                                                  benchmark::Counter::kInvert);
}
BENCHMARK(BM_ClassifyPlane)
    ->ArgNames({"r_cells", "threads"})
    ->ArgsProduct({{2, 8, 24}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
