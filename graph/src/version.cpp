#include "lodgraph/lodgraph.hpp"

namespace lodgraph {
const char* versionString() { return LODGRAPH_VERSION_STRING; }
}  // namespace lodgraph
