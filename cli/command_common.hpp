// Helpers shared by the `lod` and `eval` commands.
#pragma once
#include <map>
#include <string>
#include <vector>

namespace lodgraph::cli {

// `--set name=value` strings to a map; a malformed one is a usage error naming --set.
std::map<std::string, std::string> setsToMap(const std::vector<std::string>& sets);

// Longest side of the input's bounding box, through the same ReadMesh node the chain graph uses, in
// the run's cache (cacheDir empty: memory only), so the chain's own ReadMesh is then a cache hit and
// a re-run does not parse the asset again.
double assetLongestSide(const std::string& input, const std::string& cacheDir);

}  // namespace lodgraph::cli
