// Node ExportClassification: Loubet & Neyret 2017, Fig. 6 style pictures of the Sec. 3.1 macro-surface
// analysis. Reads the per-face `macro` property set by ClassifyMacroSurfaces; writes nothing itself
// (returns a FileSet the engine writes atomically).
#include "classify/ExportClassification.hpp"

#include "common/ply.hpp"
#include "common/preview.hpp"

namespace lodgraph {

Rgb classificationColour(bool macro) { return macro ? Rgb{0.10f, 0.75f, 0.15f} : Rgb{0.85f, 0.10f, 0.08f}; }

FileSet classificationFiles(const Mesh& m, const std::string& prefix, int imageSize, OpenMesh::Vec3d view) {
  if (prefix.empty()) throw ParamError("path", "must name an output prefix (e.g. \"out/classify\")");
  if (imageSize < 8 || imageSize > 8192) throw ParamError("size", "must be in [8, 8192] pixels");
  const size_t nf = m.faceCount();
  PlyOptions opt;
  opt.attributes = false;
  opt.comment = "lodgraph macro-surface classification: green = macro-surface, red = sub-resolution";
  opt.faceColors.resize(nf);
  for (size_t f = 0; f < nf; ++f) {
    const bool macro = m.macro[TriMesh::FaceHandle(int(f))] != 0;
    const Rgb c = classificationColour(macro);
    opt.faceColors[f] = {uint8_t(c[0] * 255 + 0.5f), uint8_t(c[1] * 255 + 0.5f), uint8_t(c[2] * 255 + 0.5f)};
  }
  FileSet fs;
  fs.files.push_back({prefix + ".ply", writePlyBytes(m, opt)});
  Image im = renderPreview(
      m, [&](int f) { return classificationColour(m.macro[TriMesh::FaceHandle(f)] != 0); }, imageSize,
      imageSize, view);
  fs.files.push_back({prefix + ".png", encodePng(im, true)});
  return fs;
}

NodeType makeExportClassificationNodeType() {
  NodeType t;
  t.name = "ExportClassification";
  t.version = 1;
  t.category = "export";
  t.doc =
      "Pictures of the macro-surface analysis (Loubet & Neyret 2017, Sec. 3.1, Fig. 6): <path>.ply with per-face "
      "colours and <path>.png, an orthographic preview, macro-surfaces green and sub-resolution geometry red. Input: "
      "the `mesh` output of ClassifyMacroSurfaces (its per-face `macro` property).";
  t.inputs = {{"mesh", "Mesh", "Mesh with the per-face `macro` property set (ClassifyMacroSurfaces.mesh)."}};
  t.outputs = {{"files", "Files", "<path>.ply and <path>.png."}};
  t.params = {
      pathParam("path", nullptr, "Output prefix (required): writes <path>.ply and <path>.png."),
      intParam("size", 768, 8, 8192, "pixels", "Width and height of the PNG preview (default 768)."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto m = ctx.requireInput<Mesh>("mesh");
    auto fs = std::make_shared<FileSet>(classificationFiles(*m, ctx.getString("path"), int(ctx.getInt("size"))));
    ctx.output<FileSet>("files", fs);
  };
  return t;
}

static const bool kRegistered = registerNode(makeExportClassificationNodeType());

}  // namespace lodgraph
