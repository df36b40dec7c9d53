// Node ClassifyMacroSurfaces (Loubet & Neyret 2017, Sec. 3.1 + Appendix A: macro-surface analysis).
// Input: the welded mesh (geometry + topology). Outputs: the same mesh with the per-face `macro`
// property set (no other attribute touched), per-face debugging data and a statistics table.
#include "classify/ClassifyMacroSurfaces.hpp"

#include <cmath>
#include <sstream>

#include "classify/MacroSurfaces.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

NodeType makeClassifyMacroSurfacesNodeType() {
  NodeType t;
  t.name = "ClassifyMacroSurfaces";
  t.version = 1;
  t.category = "mesh";
  t.doc =
      "Macro-surface analysis (Loubet & Neyret 2017, Sec. 3.1 and Appendix A). Step 1: a triangle is a potential "
      "macro-surface iff I, the points of M ∩ S connected to its barycenter x inside M ∩ B (S the sphere of radius "
      "`resolution` at x, B its ball), has exactly one connected component. Step 2: connected pieces of potential "
      "macro triangles are kept iff their minimal bounding sphere is larger than S. Takes the welded mesh (the "
      "analysis follows its topology: unwelded seams cut it). Output `mesh` is the input with the per-face `macro` "
      "property set. Empty mesh: empty result. Non-manifold vertices connect all their fans.";
  t.inputs = {{"mesh", "Mesh", "Welded triangle mesh (only geometry and topology are used)."}};
  t.outputs = {
      {"mesh", "Mesh", "The input mesh with the per-face `macro` property set (1 macro-surface, 0 sub-resolution)."},
      {"flags", "FaceData", "FaceData \"macro\": 1 per macro-surface face, 0 otherwise."},
      {"components", "FaceData",
       "FaceData \"components\": number of connected components of I per face (step 1; 1 = potential macro)."},
      {"pieces", "FaceData", "FaceData \"piece\": step-2 piece id of potential-macro faces (numbered by lowest face), -1 otherwise."},
      {"stats", "Table",
       "faces, macro_faces, macro_percent, potential_faces, pieces, kept_pieces, mean_visited_faces, "
       "non_manifold_vertices, resolution (deterministic: timings go to the log)."},
  };
  t.params = {floatParam("resolution", nullptr, 0.0, std::numeric_limits<double>::infinity(), "world units",
                         "Target spatial resolution r = radius of the analysis sphere S (required, > 0). Typically "
                         "the LoD's voxel size; no safe default exists, it depends on the asset's scale.",
                         true)};
  t.compute = [](ComputeContext& ctx) {
    auto in = ctx.requireInput<Mesh>("mesh");
    const double r = ctx.getFloat("resolution");
    classify::ClassifyResult res = classify::classifyMacroSurfaces(*in, r, ctx.interrupter());
    const size_t nf = in->faceCount();

    auto out = std::make_shared<Mesh>(*in);
    for (size_t f = 0; f < nf; ++f) out->macro[TriMesh::FaceHandle(int(f))] = res.macro[f];

    auto flags = std::make_shared<FaceData>();
    flags->name = "macro";
    flags->values.assign(res.macro.begin(), res.macro.end());
    auto comps = std::make_shared<FaceData>();
    comps->name = "components";
    comps->values.assign(res.components.begin(), res.components.end());
    auto pieces = std::make_shared<FaceData>();
    pieces->name = "piece";
    pieces->values.assign(res.piece.begin(), res.piece.end());

    auto stats = std::make_shared<Table>();
    auto& d = stats->data;
    d["resolution"] = r;
    d["faces"] = nf;
    d["macro_faces"] = res.macroFaces;
    d["macro_percent"] = nf ? 100.0 * double(res.macroFaces) / double(nf) : 0.0;
    d["potential_faces"] = res.potentialFaces;
    d["pieces"] = res.pieceKept.size();
    d["kept_pieces"] = res.keptPieces;
    d["mean_visited_faces"] = nf ? double(res.visitedFaces) / double(nf) : 0.0;
    d["non_manifold_vertices"] = res.nonManifoldVertices;

    std::ostringstream msg;
    msg << "macro faces " << res.macroFaces << "/" << nf << ", pieces kept " << res.keptPieces << "/"
        << res.pieceKept.size() << ", step 1 " << res.step1Seconds << " s ("
        << (nf ? 1e6 * res.step1Seconds / double(nf) : 0.0) << " us/tri wall), step 2 " << res.step2Seconds << " s";
    ctx.log().info(msg.str());

    ctx.output<Mesh>("mesh", out);
    ctx.output<FaceData>("flags", flags);
    ctx.output<FaceData>("components", comps);
    ctx.output<FaceData>("pieces", pieces);
    ctx.output<Table>("stats", stats);
  };
  return t;
}

static const bool kRegistered = registerNode(makeClassifyMacroSurfacesNodeType());

}  // namespace lodgraph
