// Node PrefilterReplay: applies a Simplify collapse record to the per-face reflectance of the level's
// input mesh (Loubet & Neyret 2017, Sec. 4.3, eq. 4.11-4.12), so a texture edit re-bakes and replays
// while the geometric simplification stays cached. Algorithm: simplify.hpp (replayPrefilter).
#pragma once
#include "lodgraph/node.hpp"

namespace lodgraph {

NodeType makePrefilterReplayNodeType();

}  // namespace lodgraph
