// Node Simplify: macro-surface edge-collapse simplification (Loubet & Neyret 2017, Sec. 4.1) producing
// the collapse record with the eq. 4.11 pre-filtering weights (Sec. 4.3). Algorithm: simplify.hpp.
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makeSimplifyNodeType();

}  // namespace lodgraph
