// Node LodManifest: writes the LoD chain's manifest.json (schemas/manifest.schema.json): the per-level
// entries folded by ManifestLevel plus the input's content hashes (Loubet & Neyret 2017, Sec. 6.2-6.3).
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makeLodManifestNodeType();

}  // namespace lodgraph
