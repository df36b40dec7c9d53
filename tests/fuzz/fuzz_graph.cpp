// libFuzzer target: graph files — JSON parse, template expansion (vars, ${expr}, repeat blocks,
// carry), and validation against the real built-in node registry (graph/src/graph.cpp, expr.cpp).
//
// Input: a graph document, optionally followed by a line "@@set" and --set overrides, one
// "name=value" per line. parseGraph must return a Graph or throw a lodgraph::Error (ValidationError
// with JSON pointers); on success the result must satisfy the documented invariants: nodes
// topologically sorted, every input names an earlier node with that output port, the index is
// consistent, and parsing is deterministic (same text → same expanded graph).
#include <cstdint>
#include <cstdlib>
#include <map>
#include <string>

#include "builtin.hpp"
#include "fuzz_common.hpp"
#include "lodgraph/graph.hpp"

using namespace lodgraph;

namespace {

void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_graph: invariant violated: %s\n", what);
    std::abort();
  }
}

bool hasOutput(const NodeType& t, const std::string& port) {
  for (const auto& p : t.outputs)
    if (p.name == port) return true;
  return false;
}

void checkGraph(const Graph& g, const Graph& again) {
  check(g.nodes.size() == g.index.size(), "index size == node count");
  check(g.nodes.size() == again.nodes.size(), "deterministic node count");
  for (size_t i = 0; i < g.nodes.size(); ++i) {
    const NodeInstance& n = g.nodes[i];
    check(n.type != nullptr, "every node has a type");
    auto it = g.index.find(n.id);
    check(it != g.index.end() && it->second == i, "index maps id to position");
    check(again.nodes[i].id == n.id && again.nodes[i].params == n.params, "deterministic expansion");
    for (const auto& [port, ref] : n.inputs) {
      auto src = g.index.find(ref.node);
      check(src != g.index.end(), "input names an existing node");
      check(src->second < i, "nodes are topologically sorted");
      check(hasOutput(*g.nodes[src->second].type, ref.port), "input names an output port of its source");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (loadBuiltinNodes() == 0) {
    std::fprintf(stderr, "fuzz_graph: no built-in node types registered\n");
    std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  std::map<std::string, std::string> overrides;
  const std::string sep = "\n@@set\n";
  if (size_t at = text.find(sep); at != std::string::npos) {
    std::string rest = text.substr(at + sep.size());
    text.resize(at);
    size_t pos = 0;
    while (pos <= rest.size()) {
      size_t nl = rest.find('\n', pos);
      std::string line = rest.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
      if (size_t eq = line.find('='); eq != std::string::npos) overrides[line.substr(0, eq)] = line.substr(eq + 1);
      if (nl == std::string::npos) break;
      pos = nl + 1;
    }
  }
  fuzz::expectCleanFailure(
      [&] {
        Graph g = parseGraph(text, "fuzz.graph.json", overrides);
        Graph again = parseGraph(text, "fuzz.graph.json", overrides);
        checkGraph(g, again);
        (void)g.consumers();
      },
      /*allowRuntimeError=*/false);
  return 0;
}
