// Node ClassifyMacroSurfaces: marks each triangle macro-surface or sub-resolution at a target
// resolution (Loubet & Neyret 2017, Sec. 3.1 and Appendix A; algorithm in MacroSurfaces.hpp).
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makeClassifyMacroSurfacesNodeType();

}  // namespace lodgraph
