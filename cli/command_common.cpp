#include "command_common.hpp"

#include <algorithm>
#include <sstream>

#include "default_graphs.hpp"  // generated: kGenerateTreeGraph
#include "lodgraph/lodgraph.hpp"

namespace lodgraph::cli {

std::map<std::string, std::string> setsToMap(const std::vector<std::string>& sets) {
  std::map<std::string, std::string> m;
  for (auto& s : sets) {
    auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw Error(kExitUsage, "--set", "expected name=value, got '" + s + "'");
    m[s.substr(0, eq)] = s.substr(eq + 1);
  }
  return m;
}

double assetLongestSide(const std::string& input, const std::string& cacheDir) {
  std::string text = R"({"version": 1, "vars": {"input": ""}, "nodes": {
      "read": {"type": "ReadMesh", "params": {"path": "${input}"}},
      "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}}}})";
  Graph g = parseGraph(text, "builtin:asset-size", {{"input", input}});
  RunOptions o;
  o.writeOutputs = false;
  o.cacheDir = cacheDir;
  Engine e(g, o);
  e.run();
  auto info = e.output("info", "info").as<Table>()->data;
  double side = 0;
  for (int i = 0; i < 3; ++i) side = std::max(side, info["bounds_max"][i].get<double>() - info["bounds_min"][i].get<double>());
  if (!(side > 0)) throw InputError("the mesh has an empty bounding box", input);
  return side;
}

int setUpChain(const ChainArgs& a, const std::function<int(const Graph&)>& run, ChainSetup& c) {
  c.input = a.input;
  c.out = std::filesystem::absolute(a.outDir).lexically_normal();
  if (c.input.empty()) {
    // The embedded default asset: write lodgraph's procedural tree next to the outputs, then use it.
    Graph gen = parseGraph(kGenerateTreeGraph, "builtin:generate.graph.json", {{"out", (c.out / "asset").string()}});
    if (int rc = run(gen)) return rc;
    c.input = (c.out / "asset" / "tree.obj").string();
  }
  c.sets = setsToMap(a.sets);
  c.sets["input"] = c.input;
  c.sets["out"] = c.out.string();
  c.sets["levels"] = std::to_string(a.levels);
  const double side = assetLongestSide(c.input, a.cacheDir);
  c.r0 = a.resolution > 0 ? a.resolution : side / a.voxels;
  if (side / c.r0 > 65536.0) {
    // The same bound as --voxels (at most 65536 voxels along the longest side at level 0): refused
    // before anything runs instead of building ~(side/r0)^2 voxels per level.
    std::ostringstream m;
    m.precision(6);
    m << a.resolution << " gives " << side / c.r0 << " voxels along the input's longest side (" << side
      << " world units) at level 0, more than 65536 (the --voxels limit): use a coarser --resolution";
    throw Error(kExitUsage, "--resolution", m.str());
  }
  std::ostringstream rs;
  rs.precision(17);
  rs << c.r0;
  c.sets["r0"] = rs.str();
  return 0;
}

}  // namespace lodgraph::cli
