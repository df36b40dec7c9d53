// CompareRenders node: image-space coverage and colour metrics of a LoD against the reference
// (issue 8; Loubet & Neyret 2017, Fig. 12). Algorithm: compare.hpp.
#pragma once
#include "lodgraph/node.hpp"
#include "render/compare.hpp"

namespace lodgraph {
NodeType makeCompareRendersNodeType();
}
