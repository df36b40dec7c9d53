// Umbrella header for users linking lodgraph::lodgraph.
#pragma once
#include "lodgraph/cache.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/image.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/engine.hpp"
#include "lodgraph/graph.hpp"
#include "lodgraph/node.hpp"
#include "lodgraph/plugin.hpp"
#include "lodgraph/schema.hpp"

namespace lodgraph {
const char* versionString();
// The allocator malloc resolves to in this process: "tbbmalloc" (the executables' default, see CMakeLists.txt
// LODGRAPH_TBBMALLOC), "jemalloc", or "system" (glibc's). Found at run time (dladdr of malloc), not from a build flag.
const char* allocatorName();
}
