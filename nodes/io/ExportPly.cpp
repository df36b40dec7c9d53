// ExportPly node (inspection output of Loubet & Neyret 2017 Sec. 4.2 per-face attributes).
#include "io/ExportPly.hpp"

#include "common/alpha_maps.hpp"
#include "common/ply.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"

namespace lodgraph {

NodeType makeExportPlyNodeType() {
  NodeType t;
  t.name = "ExportPly";
  t.version = 2;
  t.category = "export";
  t.doc = "Writes a mesh as binary little-endian PLY with float face properties albedo_r/g/b, specular_r/g/b, "
          "sggx_xx/yy/zz/xy/xz/yz (Mitsuba 3 order) and coverage; optionally uchar red/green/blue debug colours "
          "(macro faces green, others red). Cut-outs (default): when some face's material has an alpha map, every face also "
          "gets `list uchar float texcoord` (its 3 corner UVs if it has an alpha map, else empty) and `int alpha_map` "
          "(the index of its map in the level's manifest mesh.alpha_maps, -1 if none), so the PLY carries what the OBJ's "
          "map_d carries. Readable by lodgraph's ReadMesh (the UVs) and by OpenMesh.";
  t.inputs = {{"mesh", "Mesh", "mesh to write"}};
  t.outputs = {{"files", "Files", "the PLY file"}};
  t.params = {
      pathParam("path", nullptr, "Output .ply path."),
      enumParam("face_colors", "none", {"none", "macro", "albedo"},
                "Debug colours per face: none; macro (macro faces green, sub-resolution faces red); albedo "
                "(sRGB-encoded albedo)."),
      enumParam("cutouts", "alpha_maps", {"alpha_maps", "none"},
                "alpha_maps: faces with an alpha-mapped material carry their corner UVs and alpha map index (texcoord, "
                "alpha_map); none: the per-face properties only (the version 1 layout). Default alpha_maps."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto mesh = ctx.requireInput<Mesh>("mesh");
    PlyOptions o;
    if (ctx.getString("cutouts") == "alpha_maps") o.alphaMaps = alpha::alphaTextureFiles(*mesh);
    const std::string fc = ctx.getString("face_colors");
    if (fc != "none") {
      o.faceColors.resize(mesh->faceCount());
      for (auto f : mesh->om().faces()) {
        std::array<uint8_t, 3> c;
        if (fc == "macro") {
          c = mesh->macro[f] ? std::array<uint8_t, 3>{40, 200, 40} : std::array<uint8_t, 3>{220, 40, 40};
        } else {
          const Rgb& a = mesh->albedo[f];
          for (int i = 0; i < 3; ++i) {
            float v = std::clamp(a[i], 0.f, 1.f);
            v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
            c[i] = uint8_t(std::lround(v * 255.f));
          }
        }
        o.faceColors[f.idx()] = c;
      }
    }
    o.comment = "source " + mesh->sourceName + " colorspace " + mesh->colorSpace;
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({ctx.getString("path"), writePlyBytes(*mesh, o)});
    ctx.output<FileSet>("files", std::shared_ptr<const FileSet>(std::move(fs)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeExportPlyNodeType());

}  // namespace lodgraph
