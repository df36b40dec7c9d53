// PreviewPng node: a deterministic software-rasterized PNG preview of a (baked) mesh.
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makePreviewPngNodeType();
}
