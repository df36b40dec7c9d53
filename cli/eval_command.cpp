#include "eval_command.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "default_graphs.hpp"  // generated: kDefaultEvalGraph, kGenerateTreeGraph
#include "command_common.hpp"
#include "lodgraph/lodgraph.hpp"

namespace fs = std::filesystem;
using namespace lodgraph;

CLI::App* addEvalCommand(CLI::App& app, EvalCommand& c) {
  auto* s = app.add_subcommand("eval", "Evaluate a LoD chain against its reference and baselines: report.html, eval.csv, eval.json");
  s->add_option("input", c.input, "Input mesh (.obj/.gltf/.glb/.ply); default: lodgraph's built-in procedural tree");
  s->add_option("-o,--output", c.outDir, "Output directory (LoDs, renders, report.html, eval.csv, eval.json)")->required();
  s->add_option("--levels", c.levels, "Number of levels (r_k = r0 * 2^k)")->check(CLI::Range(1, 32));
  auto* res = s->add_option("--resolution", c.resolution, "r0, the finest level's resolution in world units (default: from --voxels)")
                  ->check(CLI::PositiveNumber);
  auto* vox = s->add_option("--voxels", c.voxels, "Without --resolution: voxels along the bounding box's longest side at level 0")
                  ->check(CLI::Range(2, 65536));
  res->excludes(vox);
  s->add_option("--graph", c.graphFile, "Use this evaluation graph instead of the built-in one (same variables)");
  s->add_option("--set", c.sets, "Override another graph variable: name=value")->type_name("NAME=VALUE");
  s->add_option("--log-json", c.logJson, "Write the run log as JSON (per node: cached/computed, seconds, why)")->type_name("FILE");
  return s;
}

namespace {

// One line per level for the terminal, from eval.json (if the graph wrote it where the default one does).
void printSummary(const fs::path& out) {
  std::ifstream in(out / "eval.json");
  if (!in) return;
  Json j;
  try {
    j = Json::parse(in);
  } catch (const std::exception&) {
    return;
  }
  if (!j.contains("rows") || !j["rows"].is_array()) return;
  std::fprintf(stderr, "%-5s %-10s %12s %12s %12s %12s\n", "level", "method", "cov_error", "cov_bias", "color_error", "bytes");
  for (auto& r : j["rows"]) {
    std::fprintf(stderr, "%-5d %-10s %12.4f %+11.2f%% %12.4f %12s\n", r.value("level", 0), r.value("method", std::string()).c_str(),
                 r.value("coverage_error", 0.0), 100 * r.value("coverage_bias", 0.0), r.value("color_error", 0.0),
                 r["bytes"].is_number() ? std::to_string(r["bytes"].get<int64_t>()).c_str() : "-");
  }
  if (j.contains("goals") && j["goals"].contains("all_ok"))
    std::fprintf(stderr, "goals: %s\n", j["goals"]["all_ok"].get<bool>() ? "all met" : "not all met (see report.html)");
}

}  // namespace

int runEvalCommand(const EvalCommand& c, const std::function<int(const Graph&)>& run) {
  if (c.graphFile.empty() && std::string(kDefaultEvalGraph).empty())
    throw Error(kExitUsage, "eval", "this lodgraph was built without examples/eval/eval.graph.json: pass --graph");
  cli::ChainSetup cs;
  if (int rc = cli::setUpChain({c.input, c.outDir, c.cacheDir, c.levels, c.resolution, c.voxels, c.sets}, run, cs)) return rc;
  const fs::path& out = cs.out;
  auto& sets = cs.sets;
  std::fprintf(stderr, "eval: %s -> %s, %d levels, r0 = %s (r_k = r0 * 2^k)\n", cs.input.c_str(), out.c_str(), c.levels,
               sets["r0"].c_str());
  Graph g = c.graphFile.empty() ? parseGraph(kDefaultEvalGraph, "builtin:eval.graph.json", sets) : loadGraph(c.graphFile, sets);
  int rc = run(g);
  if (rc == 0 && !c.quiet) {
    printSummary(out);
    std::fprintf(stderr, "report: %s\n", (out / "report.html").c_str());
  }
  return rc;
}
