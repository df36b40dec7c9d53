// Node ManifestLevel: appends one level (counts, bytes, stats and the Sec. 6.2 transition data from the
// previous level) to the LoD chain's manifest (Loubet & Neyret 2017, Sec. 6.2-6.3). See lod_export.hpp.
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makeManifestLevelNodeType();

}  // namespace lodgraph
