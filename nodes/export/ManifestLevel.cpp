// Node ManifestLevel: per-level entry of manifest.json with the transition data of Loubet & Neyret 2017
// Sec. 6.2 (vertex map LoD N -> N+1, fading faces, 8:1 voxel correspondence) and the Fig. 12 / Sec. 6.3
// compact storage accounting. Conventions: lod_export.hpp.
#include "export/ManifestLevel.hpp"

#include <filesystem>

#include "common/alpha_maps.hpp"
#include "export/lod_export.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "simplify/edge_collapse.hpp"

namespace lodgraph {

namespace {

Json filesJson(const FileSet* fs) {
  Json j = Json::object();
  if (!fs) return j;
  for (auto& f : fs->files) j[std::filesystem::path(f.path).filename().string()] = f.bytes.size();
  return j;
}

size_t filesBytes(const FileSet* fs) {
  size_t n = 0;
  if (fs)
    for (auto& f : fs->files) n += f.bytes.size();
  return n;
}

}  // namespace

NodeType makeManifestLevelNodeType() {
  registerCollapseRecordType();
  NodeType t;
  t.name = "ManifestLevel";
  t.version = 2;
  t.category = "export";
  t.doc =
      "Appends level `lod` to the LoD chain's manifest (a fold along the repeat block: `previous` is the manifest so "
      "far, or at level 0 any table describing the input, e.g. ReadMesh.stats, kept as `input_stats`). The level "
      "entry holds the resolution, triangle/vertex/voxel counts, bytes on disk per file (from the export nodes' "
      "files), the compact accounting of Fig. 12 (voxels: 16 bytes + index bytes; mesh: 12 bytes/vertex + 28 "
      "bytes/triangle), the cut-out triangles (material with an alpha map) and their alpha maps, the working colour space, the classification/simplification/voxel statistics, and the "
      "transition from the previous level (Sec. 6.2): vertex_map (previous LoD vertex -> this LoD vertex, -1 if "
      "only used by fading faces), parent_faces (this LoD face -> previous LoD face), fade_faces and fade_sources "
      "(previous-LoD faces voxelized from this level on, by index and by input `source` id) and the voxel grid "
      "(origin, voxel size; 8:1 rule). The previous LoD of level 0 is the welded input mesh. Deterministic "
      "(timings are in run.json, written by `lodgraph lod`).";
  t.inputs = {
      {"previous", "Table", "Manifest so far (carry), or at level 0 a table describing the input (ReadMesh.stats)."},
      {"mesh", "Mesh", "This LoD's mesh (the macro-surface mesh that is exported)."},
      {"record", "CollapseRecord", "Simplify.record of this level (input = the previous LoD's mesh with macro flags)."},
      {"flags", "FaceData", "ClassifyMacroSurfaces.flags of this level (per previous-LoD face: 1 macro, 0 fades out)."},
      {"leaving", "Mesh", "The previous-LoD faces that leave the macro-surfaces (FilterFaces sub_resolution of the "
                          "classified mesh): their `source` ids."},
      {"classify_stats", "Table", "ClassifyMacroSurfaces.stats", true},
      {"simplify_stats", "Table", "Simplify.stats", true},
      {"voxel_stats", "Table", "VoxelAggregate.stats (voxels, compact_bytes, ...)"},
      {"volume", "Volume", "VoxelAggregate.volume (grid transform: origin and voxel size)"},
      {"ply", "Files", "ExportPly files of this level (bytes on disk)", true},
      {"obj", "Files", "ExportObj files of this level (bytes on disk)", true},
      {"vdb", "Files", "ExportVdb files of this level (bytes on disk)", true},
  };
  t.outputs = {{"manifest", "Table", "The manifest with this level appended to `levels`."}};
  t.params = {
      intParam("lod", nullptr, 0, 64, "", "Level index k (required); must equal the number of levels already in `previous`."),
      floatParam("resolution", nullptr, 0.0, std::numeric_limits<double>::infinity(), "world units",
                 "r_k of this level (required, > 0).", true),
      boolParam("transition_arrays", true,
                "Write the per-vertex / per-face transition arrays (vertex_map, parent_faces, fade_faces, "
                "fade_sources). false keeps only their sizes (smaller manifests for huge assets). Default true."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto prev = ctx.requireInput<Table>("previous");
    auto mesh = ctx.requireInput<Mesh>("mesh");
    auto rec = ctx.requireInput<CollapseRecord>("record");
    auto flags = ctx.requireInput<FaceData>("flags");
    auto leaving = ctx.requireInput<Mesh>("leaving");
    auto vstats = ctx.requireInput<Table>("voxel_stats");
    auto vol = ctx.requireInput<Volume>("volume");
    auto cstats = ctx.input<Table>("classify_stats");
    auto sstats = ctx.input<Table>("simplify_stats");
    auto ply = ctx.input<FileSet>("ply");
    auto obj = ctx.input<FileSet>("obj");
    auto vdb = ctx.input<FileSet>("vdb");
    const int k = int(ctx.getInt("lod"));
    const double r = ctx.getFloat("resolution");
    const bool arrays = ctx.getBool("transition_arrays");

    Json man;
    if (prev->data.is_object() && prev->data.contains("levels")) {
      man = prev->data;
    } else {
      man = Json::object();
      man["input_stats"] = prev->data;
      man["levels"] = Json::array();
    }
    if (man["levels"].size() != size_t(k))
      throw InputError("level " + std::to_string(k) + " appended to a manifest with " + std::to_string(man["levels"].size()) +
                       " levels (connect the previous level's manifest)");

    // Transition: previous LoD (classified = simplify input) -> simplified -> this LoD (macro faces kept).
    const Mesh& simplified = *rec->geometry;
    if (flags->faceCount() != rec->inFaces || leaving->faceCount() > rec->inFaces)
      throw InputError("flags/leaving do not belong to this level's record (" + std::to_string(flags->faceCount()) + " flags, " +
                       std::to_string(rec->inFaces) + " record faces)");
    std::vector<uint8_t> keep(simplified.faceCount());
    for (auto f : simplified.om().faces()) keep[size_t(f.idx())] = simplified.macro[f] != 0;
    std::vector<int32_t> toLod = lodexport::subsetVertexMap(simplified, keep, *mesh);
    Json vmap = Json::array(), parents = Json::array(), fade = Json::array(), fadeSrc = Json::array();
    size_t fadingVertices = 0;
    for (size_t v = 0; v < rec->vertexMap.size(); ++v) {
      int32_t s = rec->vertexMap[v];
      int32_t m = s >= 0 ? toLod[size_t(s)] : -1;
      fadingVertices += m < 0;
      if (arrays) vmap.push_back(m);
    }
    size_t nParents = 0;
    for (size_t f = 0; f < keep.size(); ++f)
      if (keep[f]) {
        ++nParents;
        if (arrays) parents.push_back(rec->outFaceSource[f]);
      }
    size_t nFade = 0;
    for (size_t f = 0; f < flags->faceCount(); ++f)
      if (flags->at(f) == 0.f) {
        ++nFade;
        if (arrays) fade.push_back(f);
      }
    if (nFade != leaving->faceCount())
      throw InputError("leaving has " + std::to_string(leaving->faceCount()) + " faces, flags mark " + std::to_string(nFade));
    if (arrays)
      for (auto f : leaving->om().faces()) fadeSrc.push_back(leaving->source[f]);

    auto density = vol->find("density");
    if (!density) throw InputError("volume has no density grid");
    const auto& xf = density->transform();
    const openvdb::Vec3d c0 = xf.indexToWorld(openvdb::Vec3d(0, 0, 0));
    const double vs = xf.voxelSize()[0];
    const Json origin = {c0[0] - 0.5 * vs, c0[1] - 0.5 * vs, c0[2] - 0.5 * vs};

    Json lvl;
    lvl["lod"] = k;
    lvl["resolution"] = r;
    lvl["color_space"] = mesh->colorSpace;
    const size_t nv = mesh->vertexCount(), nf = mesh->faceCount();
    lvl["mesh"] = {{"triangles", nf},
                   {"vertices", nv},
                   {"files", filesJson(ply.get())},
                   {"obj_files", filesJson(obj.get())},
                   {"bytes_on_disk", filesBytes(ply.get())},
                   {"compact_bytes", lodexport::compactMeshBytes(nv, nf)}};
    // Cut-outs: faces whose material has an alpha map (ExportObj keeps their UVs and the map).
    lvl["mesh"]["cutout_triangles"] = lodexport::cutoutFaceCount(*mesh);
    lvl["mesh"]["alpha_maps"] = alpha::alphaTextureFiles(*mesh);
    const size_t voxels = vstats->data.value("voxels", size_t(0));
    lvl["voxels"] = {{"count", voxels},
                     {"voxel_size", vs},
                     {"origin", origin},
                     {"files", filesJson(vdb.get())},
                     {"bytes_on_disk", filesBytes(vdb.get())},
                     {"compact_bytes", vstats->data.value("compact_bytes", size_t(0))}};
    lvl["compact_bytes"] = lodexport::compactMeshBytes(nv, nf) + vstats->data.value("compact_bytes", size_t(0));
    lvl["bytes_on_disk"] = filesBytes(ply.get()) + filesBytes(obj.get()) + filesBytes(vdb.get());
    lvl["stats"] = {{"classify", cstats ? cstats->data : Json(nullptr)},
                    {"simplify", sstats ? sstats->data : Json(nullptr)},
                    {"voxels", vstats->data}};
    Json tr;
    tr["from"] = k == 0 ? std::string("input") : "lod" + std::to_string(k - 1);
    tr["from_vertices"] = rec->vertexMap.size();
    tr["from_faces"] = rec->inFaces;
    tr["fading_faces"] = nFade;
    tr["fading_only_vertices"] = fadingVertices;
    if (arrays) {
      tr["vertex_map"] = std::move(vmap);
      tr["parent_faces"] = std::move(parents);
      tr["fade_faces"] = std::move(fade);
      tr["fade_sources"] = std::move(fadeSrc);
    }
    (void)nParents;
    tr["voxel_parent_rule"] = "voxel j of level k lies in voxel floor(j/2) (per axis) of level k+1; shared origin";
    lvl["transition"] = std::move(tr);
    man["levels"].push_back(std::move(lvl));
    auto out = std::make_shared<Table>();
    out->data = std::move(man);
    ctx.output<Table>("manifest", std::shared_ptr<const Table>(std::move(out)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeManifestLevelNodeType());

}  // namespace lodgraph
