// Render node: deterministic Embree renders of a reference mesh or a LoD (mesh + volume) from
// orthographic cameras (issue 8; Loubet & Neyret 2017, Sec. 6.3 and Fig. 12). Algorithm: render.hpp.
#pragma once
#include "lodgraph/node.hpp"
#include "render/render_core.hpp"

namespace lodgraph {
NodeType makeRenderNodeType();
}
