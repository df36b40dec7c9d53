#include "builtin.hpp"

#include "lodgraph/node.hpp"

namespace lodgraph {
size_t loadBuiltinNodes() { return NodeRegistry::instance().all().size(); }
}  // namespace lodgraph
