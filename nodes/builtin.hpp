// The built-in node library (liblodgraph_nodes). Node types register themselves statically when
// the library is loaded; calling loadBuiltinNodes() guarantees the library is linked and loaded
// (linkers drop shared libraries whose symbols are never referenced).
#pragma once
#include <cstddef>

namespace lodgraph {
// Returns the number of registered node types.
size_t loadBuiltinNodes();
}  // namespace lodgraph
