// FilterFaces: keeps the macro-surface or the sub-resolution faces of a mesh.
#pragma once
#include "lodgraph/node.hpp"
namespace lodgraph {
NodeType makeFilterFacesNodeType();
}
