// GenerateTree: lodgraph's own deterministic procedural test asset (the embedded default of
// `lodgraph lod`): a tapered trunk, two levels of branch cylinders (open, no caps, UV seams),
// alpha-textured leaf quads (an RGBA leaf texture written through OIIO) and a large flat ground
// plate — the mix of macro-surfaces and sub-resolution geometry the paper's method separates.
#pragma once
#include <string>

#include "lodgraph/data/files.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {

struct TreeParams {
  uint64_t seed = 1;
  double height = 4.0;        // trunk height, world units
  int branches = 9;           // first-level branches
  int twigs = 5;              // second-level branches per branch
  int leavesPerTwig = 16;
  double leafSize = 0.3;     // leaf quad length, world units
  double groundSize = 8.0;   // ground plate side, world units
  int textureSize = 256;      // leaf / bark texture resolution, pixels
  std::string name = "tree";
};

// Files: <dir>/<name>.obj, <dir>/<name>.mtl, <dir>/<name>_bark.png, <dir>/<name>_leaf.png.
FileSet generateTree(const TreeParams& p, const std::string& dir);

NodeType makeGenerateTreeNodeType();

}  // namespace lodgraph
