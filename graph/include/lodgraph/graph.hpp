// Graph files: parsing, template expansion and validation (before anything runs).
//
// Format (version 1):
//   {
//     "version": 1,
//     "vars":   {"input": "tree.obj", "levels": 5, "r0": 0.01},
//     "nodes":  {"read": {"type": "ReadMesh", "params": {"path": "${input}"}, "inputs": {}}},
//     "repeat": {                                  // optional: a sub-graph instantiated N times
//       "lod": {
//         "count": "${levels}", "index": "k",     // instances lod0 .. lod{count-1}
//         "vars":  {"r": "${r0 * 2^k}"},           // per-instance variables
//         "carry": {"macro": {"init": "read.mesh", "next": "simplify.mesh"}},
//         "nodes": {"simplify": {"type": "...", "inputs": {"mesh": "${macro}"}}}
//       }
//     }
//   }
// An input names "node.port". Inside a repeat block, a local node name refers to the same
// instance ("lod2/simplify"); other names refer to top-level nodes or to explicit instances
// ("lod0/simplify.mesh"). A carry variable is `init` in instance 0 and the previous instance's
// `next` output afterwards: a fold along the LoD chain, so an N-level chain is one block.
#pragma once
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/error.hpp"
#include "lodgraph/expr.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {

constexpr int kGraphFormatVersion = 1;

struct InputRef {
  std::string node;  // expanded node id
  std::string port;
};

struct NodeInstance {
  std::string id;        // expanded id: "read", "lod2/simplify"
  std::string pointer;   // JSON pointer of its definition: "/nodes/read", "/repeat/lod/nodes/simplify"
  std::string instance;  // "" or "lod[k=2]" for repeat instances (shown in messages)
  const NodeType* type = nullptr;
  Json params;  // resolved, defaults filled, canonical (floats as double, sorted keys)
  std::map<std::string, InputRef> inputs;
  std::string where() const { return instance.empty() ? pointer : pointer + " (" + id + ")"; }
};

struct Graph {
  std::string file;  // the graph file ("" when parsed from memory)
  VarMap vars;
  std::vector<NodeInstance> nodes;  // topologically sorted
  std::map<std::string, size_t> index;
  const NodeInstance* find(const std::string& id) const;
  // For each node, the indices of the nodes that consume one of its outputs.
  std::vector<std::vector<size_t>> consumers() const;
};

// Parses, expands and validates. `overrides` are --set name=value pairs (values parsed as JSON
// numbers/bools when they look like one, else strings). Throws ValidationError with every problem
// found, each with its JSON pointer.
Graph parseGraph(const std::string& text, const std::string& file,
                 const std::map<std::string, std::string>& overrides = {},
                 const NodeRegistry& registry = NodeRegistry::instance());
Graph loadGraph(const std::string& path, const std::map<std::string, std::string>& overrides = {},
                const NodeRegistry& registry = NodeRegistry::instance());

// Checks one param value against its spec. Returns the canonical value or sets `error`.
Json checkParam(const ParamSpec& spec, const Json& value, std::string& error);

}  // namespace lodgraph
