// ExportJson: writes a Table as a pretty-printed JSON file (atomically, by the engine).
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeExportJsonNodeType();
}
