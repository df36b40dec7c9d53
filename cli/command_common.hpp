// Helpers shared by the `lod` and `eval` commands.
#pragma once
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "lodgraph/graph.hpp"

namespace lodgraph::cli {

// `--set name=value` strings to a map; a malformed one is a usage error naming --set.
std::map<std::string, std::string> setsToMap(const std::vector<std::string>& sets);

// Longest side of the input's bounding box, through the same ReadMesh node the chain graph uses, in
// the run's cache (cacheDir empty: memory only), so the chain's own ReadMesh is then a cache hit and
// a re-run does not parse the asset again.
double assetLongestSide(const std::string& input, const std::string& cacheDir);

// What `lod` and `eval` share before they run their graph: the input (lodgraph's built-in tree,
// generated into OUT/asset by `run`, when none is given), the absolute output directory, the graph
// variables (--set plus input, out, levels, r0) and r0 (--resolution, else the asset's longest side /
// --voxels; at most 65536 voxels along it, as --voxels, refused before anything runs).
struct ChainSetup {
  std::string input;
  std::filesystem::path out;
  std::map<std::string, std::string> sets;
  double r0 = 0;
};
struct ChainArgs {
  std::string input, outDir, cacheDir;
  int levels = 5;
  double resolution = 0;
  int voxels = 256;
  std::vector<std::string> sets;
};
// Returns the generator's exit code when it fails (then `setup` is incomplete), else 0.
int setUpChain(const ChainArgs& a, const std::function<int(const Graph&)>& run, ChainSetup& setup);

}  // namespace lodgraph::cli
