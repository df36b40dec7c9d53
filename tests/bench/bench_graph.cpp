// Engine overhead: validate + schedule a generated 500-node graph; cost per node of a fully cached
// re-run (key computation + action lookup + existence checks on the disk cache).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <sstream>

#include "lodgraph/data/table.hpp"
#include "lodgraph/lodgraph.hpp"

using namespace lodgraph;
namespace fs = std::filesystem;

namespace {

const bool kRegistered = [] {
  NodeType t;
  t.name = "BenchNode";
  t.category = "bench";
  t.doc = "value = param + sum of inputs";
  t.inputs = {{"a", "Table", "", true}, {"b", "Table", "", true}};
  t.outputs = {{"out", "Table", ""}};
  t.params = {floatParam("value", 0.0, -1e9, 1e9, "", "added value")};
  t.compute = [](ComputeContext& c) {
    double v = c.getFloat("value");
    for (const char* p : {"a", "b"})
      if (auto x = c.input<Table>(p)) v += x->data["value"].get<double>();
    auto tab = std::make_shared<Table>();
    tab->data["value"] = v;
    c.output("out", std::shared_ptr<const Table>(tab));
  };
  return registerNode(t);
}();

// A layered DAG: each node takes inputs from two nodes of the previous layer.
std::string makeGraph(int n) {
  std::ostringstream os;
  os << R"({"version": 1, "nodes": {)";
  const int width = 10;
  for (int i = 0; i < n; ++i) {
    os << (i ? "," : "") << "\"n" << i << "\": {\"type\": \"BenchNode\", \"params\": {\"value\": " << i << "}";
    if (i >= width) os << ", \"inputs\": {\"a\": \"n" << (i - width) << ".out\", \"b\": \"n" << (i - width + 1 - (i % width == width - 1 ? width : 0)) << ".out\"}";
    os << "}";
  }
  os << "}}";
  return os.str();
}

void BM_Validate500(benchmark::State& s) {
  std::string text = makeGraph(500);
  for (auto _ : s) {
    Graph g = parseGraph(text, "");
    benchmark::DoNotOptimize(g.nodes.size());
  }
  s.counters["us_per_node"] = benchmark::Counter(s.iterations() * 500.0 / 1e6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Validate500)->Unit(benchmark::kMillisecond);

void BM_ColdRunMemory500(benchmark::State& s) {
  Graph g = parseGraph(makeGraph(500), "");
  for (auto _ : s) {
    Engine e(g, RunOptions{});
    benchmark::DoNotOptimize(e.run().computed());
  }
  s.counters["us_per_node"] = benchmark::Counter(s.iterations() * 500.0 / 1e6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_ColdRunMemory500)->Unit(benchmark::kMillisecond);

void BM_CachedRerunDisk500(benchmark::State& s) {
  Graph g = parseGraph(makeGraph(500), "");
  fs::path dir = fs::temp_directory_path() / ("lodgraph_bench_cache_" + std::to_string(::getpid()));
  RunOptions o;
  o.cacheDir = dir.string();
  {
    Engine e(g, o);
    e.run();
  }
  for (auto _ : s) {
    Engine e(g, o);
    auto rep = e.run();
    if (rep.computed() != 0) s.SkipWithError("re-run computed nodes");
  }
  s.counters["us_per_node"] = benchmark::Counter(s.iterations() * 500.0 / 1e6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  fs::remove_all(dir);
}
BENCHMARK(BM_CachedRerunDisk500)->Unit(benchmark::kMillisecond);

}  // namespace
