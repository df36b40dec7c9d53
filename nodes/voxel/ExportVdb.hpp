// ExportVdb node: the .vdb file of a Volume (OpenVDB 10 stream format; loads in vdb_print / Blender).
#pragma once
#include "lodgraph/node.hpp"

#include <string>

#include "lodgraph/data/volume.hpp"

namespace lodgraph {
NodeType makeExportVdbNodeType();

}
