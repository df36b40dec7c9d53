#include "command_common.hpp"

#include <algorithm>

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

}  // namespace lodgraph::cli
