// CompareRenders node: Loubet & Neyret 2017, Fig. 12 (occlusion error measured in image space).
#include "render/CompareRenders.hpp"

#include <cstdio>

#include "common/preview.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

NodeType makeCompareRendersNodeType() {
  render::registerRenderImagesType();
  NodeType t;
  t.name = "CompareRenders";
  t.version = 1;
  t.category = "render";
  t.doc =
      "Image-space metrics of a LoD's renders against the reference's (Loubet & Neyret 2017, Fig. 12; same cameras "
      "required). Per camera and averaged: coverage_error = mean |a_ref - a_lod| over object pixels (a_ref or a_lod "
      "> 1e-3); coverage_bias = (sum a_lod - sum a_ref) / sum a_ref; color_error = mean over pixels covered in both "
      "of the mean absolute difference of un-premultiplied linear RGB of the shaded pass (and a min(a)-weighted "
      "variant). Heat map PNG per camera: a_lod - a_ref, red = LoD covers more, blue = less, white = equal.";
  t.inputs = {{"reference", "Renders", "Renders of the reference (Render.images)."},
              {"lod", "Renders", "Renders of the LoD with the same cameras (Render.images)."}};
  t.outputs = {{"table", "Table", "cameras[] (coverage_error, coverage_bias, color_error, color_error_weighted, pixel "
                                  "counts, alpha sums), mean{...} over cameras, pooled{coverage_error, coverage_bias}."},
               {"files", "Files", "<path>_<kk>.png coverage-difference heat maps (empty when path is empty)."}};
  t.params = {pathParam("path", "", "Output prefix of the heat map PNGs <path>_<kk>.png. Default empty: no files."),
              floatParam("heatmap_scale", 0.5, 0.0, 1.0, "coverage",
                         "Coverage difference shown fully saturated in the heat map. Default 0.5.", true)};
  t.compute = [](ComputeContext& c) {
    auto ref = c.requireInput<render::RenderImages>("reference");
    auto lod = c.requireInput<render::RenderImages>("lod");
    auto m = render::compareRenders(*ref, *lod);
    auto tab = std::make_shared<Table>();
    tab->data = render::metricsTable(m);
    auto files = std::make_shared<FileSet>();
    const std::string path = c.getString("path");
    if (!path.empty()) {
      for (size_t i = 0; i < ref->cameras.size(); ++i) {
        char suffix[32];
        std::snprintf(suffix, sizeof suffix, "_%02zu", i);
        Image h = render::coverageHeatmap(ref->coverage[i], lod->coverage[i], c.getFloat("heatmap_scale"));
        files->files.push_back({path + suffix + ".png", encodePng(h, false)});
      }
    }
    c.output<Table>("table", std::shared_ptr<const Table>(tab));
    c.output<FileSet>("files", std::shared_ptr<const FileSet>(files));
  };
  return t;
}

static const bool kRegistered = registerNode(makeCompareRendersNodeType());

}  // namespace lodgraph
