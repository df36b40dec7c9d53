// Node PrefilterReplay (Loubet & Neyret 2017, Sec. 4.3: eq. 4.11 weights applied linearly, eq. 4.12).
// A sparse linear pass over the collapse record: equals the Simplify node's own output bit for bit when
// given the same attributes (both call simplify::replayPrefilter).
#include "simplify/PrefilterReplay.hpp"

#include "lodgraph/data/mesh.hpp"
#include "simplify/edge_collapse.hpp"

namespace lodgraph {

NodeType makePrefilterReplayNodeType() {
  registerCollapseRecordType();
  NodeType t;
  t.name = "PrefilterReplay";
  t.version = 1;
  t.category = "mesh";
  t.cachePolicy = CachePolicy::Memory;  // ~10 ms of compute vs writing and reading a mesh of the level
  t.doc =
      "Replays a Simplify collapse record over the per-face reflectance (diffuse albedo, specular albedo, coverage, "
      "6 world-space SGGX coefficients) of the attributed input mesh of that level, applying the stored eq. 4.11 "
      "weights collapse by collapse (Loubet & Neyret 2017, Sec. 4.3, eq. 4.12). Output: the simplified geometry "
      "with pre-filtered attributes, materials and per-corner UVs from the attributed mesh. The attributed mesh "
      "must have exactly the geometry that was simplified (checked by hash, memoized on the mesh's topology; InputError "
      "otherwise). Cost O(record entries + output faces): the output shares the record's geometry (copy-on-write; "
      "its own copy only if the attributed mesh's corner UVs differ from the simplified mesh's), and with no "
      "collapse it also shares the input's attribute columns.";
  t.inputs = {{"record", "CollapseRecord", "Collapse record from Simplify."},
              {"mesh", "Mesh",
               "The attributed input mesh of this level (e.g. from baking, or the previous level's replay), same "
               "geometry as Simplify's input."}};
  t.outputs = {{"mesh", "Mesh", "Simplified mesh with pre-filtered per-face attributes (garbage collected)."}};
  t.compute = [](ComputeContext& ctx) {
    auto rec = ctx.requireInput<CollapseRecord>("record");
    auto in = ctx.requireInput<Mesh>("mesh");
    auto out = simplify::replayPrefilter(*rec, *in, ctx.interrupter());
    ctx.output<Mesh>("mesh", std::shared_ptr<const Mesh>(std::move(out)));
  };
  return t;
}

static const bool kRegistered = registerNode(makePrefilterReplayNodeType());

}  // namespace lodgraph
