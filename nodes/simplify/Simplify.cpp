// Node Simplify (Loubet & Neyret 2017, Sec. 4.1 edge collapses; Sec. 4.3 pre-filtering weights).
// The output mesh is produced by replaying the record over the input's own attributes (the same code
// as PrefilterReplay), so there is a single path for pre-filtered attributes.
#include "simplify/Simplify.hpp"

#include <chrono>
#include <sstream>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "simplify/edge_collapse.hpp"

namespace lodgraph {

NodeType makeSimplifyNodeType() {
  registerCollapseRecordType();
  NodeType t;
  t.name = "Simplify";
  t.version = 8;  // 8: heap keys rounded to float (costs within 1e-7 relative order by edge id: a different collapse order on some meshes); 7: record without outCornerSource (format 3); 6: volume placement re-evaluates a rejected edge when re-queueing it (different collapse order); 5: volume sums from per-face vector areas (placements differ by round-off), length pre-check on re-queue (stats); 4: record carries the input's corner-UV hash (inUv); 3: tie break by first corner in face order (was the kernel edge index); 2: compact structure
  t.category = "mesh";
  t.doc =
      "Macro-surface simplification by edge collapse (Loubet & Neyret 2017, Sec. 4.1), resolution-based: collapses "
      "edges among macro-surface faces, cheapest QEM cost first (ties by the edge's first corner in face order, so the result does not depend on how the input mesh was built or loaded), until no legal collapse is "
      "left. Legal: the edge and every resulting edge are no longer than `resolution`, the link condition holds "
      "(manifold output), no surviving face flips or degenerates, and the optional `max_error` guard holds. "
      "Sub-resolution faces are untouched; vertices touching a sub-resolution face, mesh-boundary vertices "
      "(open boundaries, unwelded seams) and non-manifold vertices are locked (a free vertex may collapse into a "
      "locked one, at the locked position). Records the eq. 4.11 pre-filtering weights of every collapse "
      "(Sec. 4.3) so PrefilterReplay can re-filter new attributes without redoing the geometry. Only geometry "
      "and the per-face `macro` flags of the input decide the result; `mesh` carries the input's own attributes "
      "pre-filtered (the same replay code).";
  t.inputs = {{"mesh", "Mesh",
               "Welded mesh with per-face `macro` flags (e.g. from ClassifyMacroSurfaces). Connect a geometry-only "
               "mesh so texture edits do not recompute the simplification."}};
  t.outputs = {
      {"mesh", "Mesh",
       "Simplified mesh (garbage collected): the input's attributes pre-filtered by eq. 4.12; per-face macro, "
       "source and material carried from the surviving input face; per-corner UVs from the same input corner."},
      {"record", "CollapseRecord",
       "Collapse log with eq. 4.11 weights, the simplified geometry, and the input->output vertex map (LoD N -> "
       "N+1, Sec. 6.2) and face map. Feed to PrefilterReplay with the attributed mesh of this level."},
      {"stats", "Table",
       "input_faces, macro_faces, locked/free vertices, collapses, output faces/vertices, rejections by reason "
       "(length, link, flip, error), heap_pops, resolution, placement (deterministic: timings go to the log)."},
  };
  t.params = {
      floatParam("resolution", nullptr, 0.0, std::numeric_limits<double>::infinity(), "world units",
                 "Target resolution r (required, > 0): no collapsed or resulting edge may be longer. Use the same "
                 "r as the macro-surface classification of this level; it depends on the asset's scale.",
                 true),
      enumParam("placement", "volume", {"volume", "qem"},
                "Vertex placement: `volume` (default) = QEM-optimal position subject to preserving the enclosed "
                "volume (Lindstrom-Turk constraint; a collapse into a locked vertex keeps that vertex's position); "
                "`qem` = unconstrained QEM optimum (Garland-Heckbert), both regularised toward the edge midpoint "
                "in flat directions. Measured over 4 levels (r doubling): unit icosphere dV/V qem -3.4%, volume "
                "-7e-15; oak_medium trunk qem -1.7%, volume -4e-5. qem is ~1.2x (oak_film) to ~1.6x "
                "(icosphere7) faster per collapse, node time (tests/bench/bench_simplify.cpp, BM_Simplify)."),
      floatParam("max_error", 0.0, 0.0, std::numeric_limits<double>::infinity(), "world units",
                 "Optional guard: reject a collapse whose RMS quadric distance (sqrt(QEM cost / quadric area)) "
                 "exceeds this. 0 (default, safe) disables the guard: the resolution alone limits simplification."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto in = ctx.requireInput<Mesh>("mesh");
    simplify::Options opt;
    opt.resolution = ctx.getFloat("resolution");
    opt.placement = ctx.getString("placement") == "volume" ? simplify::Placement::Volume : simplify::Placement::Qem;
    opt.maxError = ctx.getFloat("max_error");
    simplify::Stats st;
    auto t0 = std::chrono::steady_clock::now();
    std::shared_ptr<const CollapseRecord> rec = simplify::simplifyMacroSurfaces(*in, opt, ctx.interrupter(), &st);
    auto t1 = std::chrono::steady_clock::now();
    auto out = simplify::replayPrefilterOnInput(*rec, *in, ctx.interrupter());  // `in` was just hashed
    auto t2 = std::chrono::steady_clock::now();
    auto stats = std::make_shared<Table>();
    stats->data = st.toJson();
    stats->data["resolution"] = opt.resolution;
    stats->data["placement"] = ctx.getString("placement");
    std::ostringstream msg;
    const double s1 = std::chrono::duration<double>(t1 - t0).count(), s2 = std::chrono::duration<double>(t2 - t1).count();
    msg << "collapses " << st.collapses << ", faces " << st.inputFaces << " -> " << st.outputFaces << ", "
        << s1 << " s (" << (st.collapses ? 1e6 * s1 / double(st.collapses) : 0.0) << " us/collapse), replay " << s2 << " s";
    ctx.log().info(msg.str());
    ctx.output<Mesh>("mesh", std::shared_ptr<const Mesh>(std::move(out)));
    ctx.output<CollapseRecord>("record", rec);
    ctx.output<Table>("stats", std::shared_ptr<const Table>(std::move(stats)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeSimplifyNodeType());

}  // namespace lodgraph
