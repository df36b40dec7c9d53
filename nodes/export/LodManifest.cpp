// Node LodManifest: the LoD chain's manifest.json (Loubet & Neyret 2017 Sec. 6.2 transition data and
// Sec. 6.3 / Fig. 12 storage accounting, per level; conventions in lod_export.hpp).
#include "export/LodManifest.hpp"

#include <cmath>
#include <filesystem>

#include "bake/bake.hpp"
#include "export/lod_export.hpp"
#include "io/ReadMesh.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

namespace {

// Every file whose contents define the chain's input: the mesh, its MTL/buffers, the textures its faces
// use, the OCIO config. Sorted, unique, in (label, path) pairs.
std::vector<std::pair<std::string, std::string>> inputFiles(const Json& params, const Mesh* mesh) {
  std::vector<std::pair<std::string, std::string>> out;
  const std::string input = params.at("input").get<std::string>();
  out.push_back({"mesh", input});
  for (auto& d : meshDependencies(input)) out.push_back({"mesh_dependency", d});
  if (mesh)
    for (auto& t : bake::usedTextureFiles(*mesh)) out.push_back({"texture", t});
  const std::string ocio = params.at("ocio_config").get<std::string>();
  if (!ocio.empty()) out.push_back({"ocio_config", ocio});
  return out;
}

}  // namespace

NodeType makeLodManifestNodeType() {
  NodeType t;
  t.name = "LodManifest";
  t.version = 1;
  t.category = "export";
  t.doc =
      "Writes manifest.json of a LoD chain (schema: schemas/manifest.schema.json): format/version, the input "
      "(path, content hashes of the mesh file, its MTL/buffer files, the textures its faces use and the OCIO "
      "config), the working colour space, the per-level entries folded by ManifestLevel (counts, bytes on disk, "
      "Fig. 12 compact bytes, stats, Sec. 6.2 transition data), the 8:1 voxel correspondence rule with the shared "
      "grid origin, the compact accounting conventions, and a pointer to run.json for timings (node outputs are "
      "deterministic bytes, so timings cannot be part of them).";
  t.inputs = {{"levels", "Table", "The manifest folded by ManifestLevel (last level's output)."},
              {"mesh", "Mesh", "The input mesh as read (its materials name the textures to hash).", true}};
  t.outputs = {{"manifest", "Table", "The manifest."}, {"files", "Files", "manifest.json"}};
  t.params = {
      pathParam("path", nullptr, "Output path of manifest.json."),
      fileParam("input", nullptr, "The chain's input mesh file (hashed)."),
      fileParam("ocio_config", "", "The OCIO config used for baking (hashed); empty: built-in / $OCIO."),
  };
  t.hashExtra = [](HashContext& ctx) {
    Value v = ctx.inputValue("mesh");
    std::shared_ptr<const Mesh> mesh = v ? v.as<Mesh>() : nullptr;
    for (auto& [label, path] : inputFiles(ctx.params(), mesh.get()))
      if (label != "mesh" && label != "ocio_config") ctx.addFile(path);
  };
  t.compute = [](ComputeContext& ctx) {
    auto levels = ctx.requireInput<Table>("levels");
    auto mesh = ctx.input<Mesh>("mesh");
    if (!levels->data.is_object() || !levels->data.contains("levels"))
      throw InputError("'levels' is not a manifest folded by ManifestLevel");
    Json man = Json::object();
    man["format"] = "lodgraph-lod-manifest";
    man["version"] = 1;
    man["levels"] = levels->data["levels"];
    Json in = Json::object();
    in["path"] = ctx.getString("input");
    in["stats"] = levels->data.value("input_stats", Json::object());
    Json hashes = Json::array();
    for (auto& [label, path] : inputFiles(ctx.params(), mesh.get()))
      hashes.push_back({{"role", label}, {"path", path}, {"xxh3_128", hashFile(path).hex()}});
    in["hashes"] = std::move(hashes);
    man["input"] = std::move(in);
    const auto& lv = man["levels"];
    man["color_space"] = lv.empty() ? Json("") : lv[0].value("color_space", Json(""));
    Json origin = lv.empty() ? Json::array({0.0, 0.0, 0.0}) : lv[0]["voxels"]["origin"];
    for (size_t k = 1; k < lv.size(); ++k)
      for (int a = 0; a < 3; ++a) {
        // Origins are recovered from each VDB transform (centre of voxel 0 minus r_k/2): equal up to rounding.
        const double d = lv[k]["voxels"]["origin"][a].get<double>() - origin[a].get<double>();
        if (!(std::abs(d) <= 1e-9 * std::max(1.0, lv[k]["voxels"]["voxel_size"].get<double>())))
          throw InputError("level " + std::to_string(k) + " has another voxel grid origin than level 0 (the 8:1 "
                           "correspondence needs one origin: do not set Voxelize.origin per level)");
      }
    man["voxel_correspondence"] = {
        {"origin", origin},
        {"rule", "all levels share the grid origin o and r_{k+1} = 2 r_k; voxel i of level k covers [o + i r_k, o + (i+1) r_k), "
                 "so voxel i of level k+1 covers voxels 2i and 2i+1 of level k per axis (8:1); VDB index i is the voxel "
                 "centred at o + (i + 1/2) r_k"}};
    man["compact_accounting"] = {
        {"voxel", "16 bytes per voxel (4 density float, 6 SGGX bytes, 3 specular bytes, 3 diffuse bytes; paper Sec. 6.3) "
                  "+ index bytes per voxel (3 up to 256^3, 6 up to 65536^3, 12 beyond; Fig. 12)"},
        {"mesh", "12 bytes per vertex (3 float32) + 28 bytes per triangle (3 uint32 indices + 16 bytes reflectance: 3 "
                 "diffuse, 3 specular, 6 SGGX, 1 coverage byte, 3 padding)"}};
    man["timings"] = "run.json";
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({ctx.getString("path"), man.dump(1) + "\n"});
    auto tab = std::make_shared<Table>();
    tab->data = std::move(man);  // no deep copy of the (large) level arrays
    ctx.output<Table>("manifest", std::shared_ptr<const Table>(std::move(tab)));
    ctx.output<FileSet>("files", std::shared_ptr<const FileSet>(std::move(fs)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeLodManifestNodeType());

}  // namespace lodgraph
