// Plugins: node types in shared libraries loaded at run time (--plugin PATH, LODGRAPH_PLUGIN_PATH).
//
// A plugin exports exactly these two C symbols (use LODGRAPH_PLUGIN below):
//   int  lodgraph_plugin_abi();                         // must return LODGRAPH_PLUGIN_ABI
//   void lodgraph_register_plugin(lodgraph::NodeRegistry*);
// A plugin built against another ABI is refused with a clear message before any of its code runs
// beyond the ABI query.
#pragma once
#include <string>
#include <vector>

#include "lodgraph/node.hpp"

#ifndef LODGRAPH_PLUGIN_ABI
#define LODGRAPH_PLUGIN_ABI 2  // 2: NodeType::cachePolicy
#endif

#define LODGRAPH_PLUGIN(registerFn)                                                             \
  extern "C" __attribute__((visibility("default"))) int lodgraph_plugin_abi() { return LODGRAPH_PLUGIN_ABI; } \
  extern "C" __attribute__((visibility("default"))) void lodgraph_register_plugin(lodgraph::NodeRegistry* r) { registerFn(*r); }

namespace lodgraph {

// Loads one plugin file (or every *.so in a directory). Throws InputError naming the file on a
// missing file, a load failure, missing symbols or an ABI mismatch.
void loadPlugin(const std::string& path, NodeRegistry& registry = NodeRegistry::instance());
// Loads every entry of a ':'-separated search path (LODGRAPH_PLUGIN_PATH).
void loadPluginPath(const std::string& searchPath, NodeRegistry& registry = NodeRegistry::instance());

}  // namespace lodgraph
