// Node ExportObj (quick-view output of the LoD chain, Loubet & Neyret 2017 Fig. 2). Algorithm: lod_export.cpp.
#include "export/ExportObj.hpp"

#include <filesystem>

#include "export/lod_export.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"

namespace lodgraph {

namespace {
// The OBJ's absolute folder: alpha maps are named relative to it (an input of the output bytes).
std::string objFolder(const std::string& objPath) {
  return std::filesystem::absolute(std::filesystem::path(objPath)).parent_path().lexically_normal().string();
}
}  // namespace

NodeType makeExportObjNodeType() {
  NodeType t;
  t.name = "ExportObj";
  t.version = 2;
  t.category = "export";
  t.doc = "Writes a mesh as Wavefront OBJ + MTL for quick viewing. OBJ cannot carry per-face colours, so faces are "
          "grouped into one material per distinct quantized albedo: the per-face albedo (linear, working colour "
          "space) is sRGB-encoded and quantized to `albedo_levels` steps per channel; material a_RRGGBB has Kd = the "
          "step's linear value, Ks = the mean specular albedo and d = the mean coverage of its faces. Vertex and face "
          "order are the mesh's (face i of the OBJ is face i of the PLY and of manifest.json). The reflectance is "
          "baked per face. Cut-outs (default): a face whose material has an alpha map (alpha-textured leaf cards) keeps "
          "its cut-out instead of the per-face coverage: the OBJ gets its corners' UVs (vt, f v/vt) and its material "
          "a_RRGGBB_<k> (k = the input material's index) has map_d = the alpha map (relative to the OBJ's folder when "
          "possible) and d = the material's opacity, so the LoD mesh renders with the same alpha test as the "
          "reference (what `lodgraph eval` measures). The MTL is written next to the OBJ with the same stem.";
  t.inputs = {{"mesh", "Mesh", "mesh with per-face albedo, specular and coverage"}};
  t.outputs = {{"files", "Files", "the .obj and .mtl files"}};
  t.params = {
      pathParam("path", nullptr, "Output .obj path; the .mtl gets the same stem."),
      intParam("albedo_levels", 32, 2, 256, "steps per channel",
               "Quantization of the sRGB-encoded albedo per channel (bounds the number of materials to levels^3). "
               "Default 32 (at most 1/62 sRGB error per channel)."),
      enumParam("cutouts", "alpha_maps", {"alpha_maps", "coverage"},
                "alpha_maps: faces with an alpha-mapped material keep their UVs and the alpha map (map_d); coverage: "
                "every face is drawn with its per-face coverage as d (no UVs, no textures referenced). Default "
                "alpha_maps."),
  };
  // The MTL names alpha maps relative to the OBJ's folder: the absolute folder is part of the output.
  t.hashExtra = [](HashContext& h) {
    if (h.params().value("cutouts", std::string("alpha_maps")) != "alpha_maps") return;
    const std::string dir = objFolder(h.params().at("path").get<std::string>());
    h.addExternal("obj folder", hashBytes(dir));
  };
  t.compute = [](ComputeContext& ctx) {
    auto mesh = ctx.requireInput<Mesh>("mesh");
    std::filesystem::path obj = ctx.getString("path");
    std::filesystem::path mtl = obj;
    mtl.replace_extension(".mtl");
    if (mtl == obj) throw ParamError("path", "must not end in .mtl");
    lodexport::ObjCutouts cut{objFolder(obj.string())};
    const bool cutouts = ctx.getString("cutouts") == "alpha_maps";
    auto files = lodexport::writeObj(*mesh, mtl.filename().string(), int(ctx.getInt("albedo_levels")), cutouts ? &cut : nullptr);
    ctx.log().info(std::to_string(mesh->faceCount()) + " triangles (" + std::to_string(files.cutoutFaces) + " with cut-outs), " +
                   std::to_string(files.materials) + " materials");
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({obj.string(), std::move(files.obj)});
    fs->files.push_back({mtl.string(), std::move(files.mtl)});
    ctx.output<FileSet>("files", std::shared_ptr<const FileSet>(std::move(fs)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeExportObjNodeType());

}  // namespace lodgraph
