// ExportVdb node: the .vdb file of a Volume (OpenVDB 10 stream format; loads in vdb_print / Blender).
#pragma once
#include "lodgraph/node.hpp"

#include <string>

#include "lodgraph/data/volume.hpp"

namespace lodgraph {
NodeType makeExportVdbNodeType();

// volumeToVdbBytes with the archive UUID (OpenVDB writes a random one per write) replaced by one
// derived from a hash of the other bytes, so the same volume always gives the same file bytes.
std::string deterministicVdbBytes(const Volume& v);
}
