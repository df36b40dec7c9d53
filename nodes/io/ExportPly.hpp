// ExportPly node: binary PLY of a mesh with lodgraph's per-face attributes (common/ply.hpp), as a
// FileSet the engine writes atomically after a successful run. Inspection output for Sec. 4.2 data.
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeExportPlyNodeType();
}
