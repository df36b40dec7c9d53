#include "lod_command.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "default_graphs.hpp"  // generated: kDefaultLodGraph, kGenerateTreeGraph
#include "command_common.hpp"
#include "lodgraph/lodgraph.hpp"

namespace fs = std::filesystem;
using namespace lodgraph;

CLI::App* addLodCommand(CLI::App& app, LodCommand& c) {
  auto* s = app.add_subcommand("lod", "Build a hybrid mesh + volume LoD chain of an asset (the main job)");
  s->add_option("input", c.input, "Input mesh (.obj/.gltf/.glb/.ply); default: lodgraph's built-in procedural tree");
  s->add_option("-o,--output", c.outDir, "Output directory")->required();
  s->add_option("--levels", c.levels, "Number of levels (r_k = r0 * 2^k)")->check(CLI::Range(1, 32));
  s->add_option("--resolution", c.resolution, "r0, the finest level's resolution in world units (default: from --voxels)")
      ->check(CLI::PositiveNumber);
  s->add_option("--voxels", c.voxels, "Without --resolution: voxels along the bounding box's longest side at level 0")
      ->check(CLI::Range(2, 65536));
  s->add_option("--graph", c.graphFile, "Use this chain graph instead of the built-in one (same variables)");
  s->add_option("--set", c.sets, "Override another graph variable: name=value")->type_name("NAME=VALUE");
  s->add_option("--log-json", c.logJson, "Write the run log as JSON (default OUTDIR/run.json: per node cached/computed, "
                                         "seconds, why; plus per-stage and per-level time sums and the wall time)")
      ->type_name("FILE");
  // The run log is the chain's timing record (manifest.json points to it): on by default.
  s->callback([&c] {
    if (c.logJson.empty()) c.logJson = (fs::path(c.outDir) / "run.json").string();
  });
  return s;
}

namespace {

// Adds to the run log (written by the runner) the wall time of the chain run and the seconds of computed nodes
// summed per stage (node type) and per level (repeat instance), so run.json answers "where did the time go".
void addTimingSummary(const std::string& logPath, double wall, const std::string& input, double r0, int levels) {
  Json j;
  {
    std::ifstream in(logPath);
    if (!in) return;
    try {
      j = Json::parse(in);
    } catch (const std::exception&) {
      return;
    }
  }
  if (!j.is_object() || !j.contains("nodes")) return;
  Json stages = Json::object(), perLevel = Json::object();
  double computedSeconds = 0;
  for (auto& n : j["nodes"]) {
    if (n.value("status", std::string()) != "computed") continue;  // cached nodes: load time only, not a stage cost
    const double s = n.value("seconds", 0.0);
    const std::string id = n.value("id", std::string());
    const std::string type = n.value("type", std::string());
    stages[type] = stages.value(type, 0.0) + s;
    auto slash = id.find('/');
    const std::string lvl = slash == std::string::npos ? std::string("top") : id.substr(0, slash);
    perLevel[lvl] = perLevel.value(lvl, 0.0) + s;
    computedSeconds += s;
  }
  j["lod"] = {{"input", input}, {"r0", r0}, {"levels", levels}, {"wall_seconds", wall},
              {"node_seconds_sum", computedSeconds}, {"seconds_per_stage", stages}, {"seconds_per_level", perLevel}};
  try {
    writeFileAtomic(logPath, j.dump(2) + "\n");
  } catch (const Error& e) {
    std::fprintf(stderr, "warning: %s\n", e.located().c_str());
  }
}

}  // namespace

int runLodCommand(const LodCommand& c, const std::function<int(const Graph&)>& run) {
  cli::ChainSetup cs;
  if (int rc = cli::setUpChain({c.input, c.outDir, c.cacheDir, c.levels, c.resolution, c.voxels, c.sets}, run, cs)) return rc;
  const std::string& input = cs.input;
  const double r0 = cs.r0;
  auto& sets = cs.sets;
  std::fprintf(stderr, "lod: %s -> %s, %d levels, r0 = %s (r_k = r0 * 2^k)\n", input.c_str(), cs.out.c_str(), c.levels,
               sets["r0"].c_str());
  Graph g = c.graphFile.empty() ? parseGraph(kDefaultLodGraph, "builtin:lod.graph.json", sets) : loadGraph(c.graphFile, sets);
  auto t0 = std::chrono::steady_clock::now();
  int rc = run(g);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!c.logJson.empty()) addTimingSummary(c.logJson, wall, input, r0, c.levels);
  return rc;
}
