// Node ExportClassification: inspection output of the macro-surface analysis (Loubet & Neyret 2017,
// Fig. 6): a PLY with per-face colours and a PNG preview, macro-surfaces green, sub-resolution red.
#pragma once
#include <string>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {

// Colour of a face in the classification pictures (linear RGB).
Rgb classificationColour(bool macro);
// The two files (<prefix>.ply, <prefix>.png) for a mesh whose per-face `macro` property is set.
FileSet classificationFiles(const Mesh& m, const std::string& prefix, int imageSize,
                            OpenMesh::Vec3d view = OpenMesh::Vec3d(0, 0, -1));

NodeType makeExportClassificationNodeType();

}  // namespace lodgraph
