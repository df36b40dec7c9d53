// Node ExportObj: quick-view Wavefront OBJ + MTL of a LoD mesh (Loubet & Neyret 2017, Fig. 2 outputs);
// one material per quantized per-face albedo (lod_export.hpp).
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makeExportObjNodeType();

}  // namespace lodgraph
