// PreviewPng node: inspection output (per-face albedo of Loubet & Neyret 2017 Sec. 4.2 shown on the
// mesh). Rasterizer: common/preview.hpp.
#include "io/PreviewPng.hpp"

#include "common/preview.hpp"
#include "lodgraph/data/files.hpp"

namespace lodgraph {

NodeType makePreviewPngNodeType() {
  NodeType t;
  t.name = "PreviewPng";
  t.version = 1;
  t.category = "export";
  t.doc = "Renders an orthographic, z-buffered, Lambert-shaded preview of a mesh coloured by its per-face albedo "
          "(faces with coverage below the cutoff are skipped, like an alpha test) and writes it as an 8-bit sRGB PNG.";
  t.inputs = {{"mesh", "Mesh", "mesh to preview (baked attributes)"}};
  t.outputs = {{"files", "Files", "the PNG file"}, {"image", "Image", "the linear preview image"}};
  t.params = {
      pathParam("path", nullptr, "Output .png path."),
      intParam("width", 512, 16, 8192, "pixels", "Image width. Default 512."),
      intParam("height", 512, 16, 8192, "pixels", "Image height. Default 512."),
      {"view", ParamType::Vec3, Json::array({0.0, 0.0, -1.0}), -std::numeric_limits<double>::infinity(),
       std::numeric_limits<double>::infinity(), false, {}, "direction", "Viewing direction (camera looks along it). Default [0,0,-1]."},
      floatParam("coverage_cutoff", 0.5, 0.0, 1.0, "", "Faces with coverage below this are not drawn. Default 0.5."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto mesh = ctx.requireInput<Mesh>("mesh");
    const Json& v = ctx.params().at("view");
    OpenMesh::Vec3d dir(v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>());
    const float cut = float(ctx.getFloat("coverage_cutoff"));
    auto im = std::make_shared<Image>(renderPreview(
        *mesh,
        [&](int f) -> Rgb {
          auto fh = TriMesh::FaceHandle(f);
          if (mesh->coverage[fh] < cut) return {-1.f, 0.f, 0.f};
          return mesh->albedo[fh];
        },
        int(ctx.getInt("width")), int(ctx.getInt("height")), dir));
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({ctx.getString("path"), encodePng(*im)});
    ctx.output<FileSet>("files", std::shared_ptr<const FileSet>(std::move(fs)));
    ctx.output<Image>("image", std::shared_ptr<const Image>(std::move(im)));
  };
  return t;
}

static const bool kRegistered = registerNode(makePreviewPngNodeType());

}  // namespace lodgraph
