// The whole LoD chain (examples/tree/lod.graph.json) on lodgraph's built-in tree: cold run
// (in-memory cache), and a re-run with nothing changed from the disk cache.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "asset/GenerateTree.hpp"
#include "lodgraph/lodgraph.hpp"

using namespace lodgraph;
namespace fs = std::filesystem;

namespace {

std::string chainGraph() {
  std::ifstream in(std::string(LODGRAPH_SOURCE_DIR) + "/examples/tree/lod.graph.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Fixture {
  fs::path dir = fs::temp_directory_path() / ("lodgraph_bench_chain_" + std::to_string(::getpid()));
  Graph g;
  Fixture() {
    for (auto& f : generateTree(TreeParams{}, (dir / "asset").string()).files) writeFileAtomic(f.path, f.bytes);
    // r0 = longest side (8, the ground plate) / 256: the default of `lodgraph lod`.
    g = parseGraph(chainGraph(), "", {{"input", (dir / "asset/tree.obj").string()}, {"out", (dir / "out").string()}, {"r0", "0.03125"}});
  }
  ~Fixture() { fs::remove_all(dir); }
};

void BM_ChainBuiltinTreeCold(benchmark::State& s) {
  Fixture fx;
  int nodes = 0;
  for (auto _ : s) {
    RunOptions o;
    o.writeOutputs = false;
    Engine e(fx.g, o);
    nodes = e.run().computed();
  }
  s.counters["nodes"] = nodes;
}
BENCHMARK(BM_ChainBuiltinTreeCold)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_ChainBuiltinTreeCachedRerun(benchmark::State& s) {
  Fixture fx;
  RunOptions o;
  o.cacheDir = (fx.dir / "cache").string();
  {
    Engine e(fx.g, o);
    e.run();
  }
  for (auto _ : s) {
    Engine e(fx.g, o);
    if (e.run().computed() != 0) s.SkipWithError("re-run computed nodes");
  }
}
BENCHMARK(BM_ChainBuiltinTreeCachedRerun)->Unit(benchmark::kMillisecond);

}  // namespace
