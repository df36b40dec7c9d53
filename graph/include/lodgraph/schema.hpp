// Generated documentation and JSON Schema, both from the node tables.
#pragma once
#include <string>
#include <nlohmann/json.hpp>
#include "lodgraph/node.hpp"

namespace lodgraph {

// JSON Schema (draft-07) for graph files, with a per-node-type schema for params and inputs.
nlohmann::json graphSchema(const NodeRegistry& r = NodeRegistry::instance());
// `lodgraph nodes --json`: every node type with its ports and params.
nlohmann::json nodesJson(const NodeRegistry& r = NodeRegistry::instance());
// `lodgraph nodes` (text) and the generated nodes/README.md (markdown).
std::string nodesText(const NodeRegistry& r = NodeRegistry::instance());
std::string nodesMarkdown(const NodeRegistry& r = NodeRegistry::instance());

}  // namespace lodgraph
