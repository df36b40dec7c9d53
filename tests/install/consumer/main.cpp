// Uses the installed library: built-in nodes load, a graph validates and runs in memory.
#include <cstdio>

#include "builtin.hpp"
#include "lodgraph/lodgraph.hpp"

int main() {
  size_t n = lodgraph::loadBuiltinNodes();
  if (n < 10 || !lodgraph::NodeRegistry::instance().find("ClassifyMacroSurfaces")) {
    std::fprintf(stderr, "built-in nodes missing (%zu)\n", n);
    return 1;
  }
  auto g = lodgraph::parseGraph(R"({"version": 1, "nodes": {"e": {"type": "EmptyMesh"}, "i": {"type": "MeshInfo", "inputs": {"mesh": "e.mesh"}}}})", "");
  lodgraph::Engine e(g, lodgraph::RunOptions{});
  e.run();
  auto info = e.output("i", "info").as<lodgraph::Table>();
  if (info->data["faces"] != 0) return 1;
  std::printf("consumer ok: %zu node types, lodgraph %s\n", n, lodgraph::versionString());
  return 0;
}
