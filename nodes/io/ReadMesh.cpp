// ReadMesh node. Input stage of Loubet & Neyret 2017: Sec. 3 (macro-surface analysis needs
// connectivity across UV seams → welding) and Sec. 4.2 (per-triangle reflectance comes from the
// input's materials). Readers: own OBJ/MTL parser (io/obj_reader), tinygltf (io/gltf_reader),
// own PLY reader (common/ply). Soup → mesh policy in io/mesh_soup.hpp.
#include "io/ReadMesh.hpp"

#include <filesystem>

#include "common/ply.hpp"
#include "io/gltf_reader.hpp"
#include "io/obj_reader.hpp"

namespace lodgraph {

namespace fs = std::filesystem;

namespace {
std::string detectFormat(const std::string& path, const std::string& format) {
  if (format != "auto") return format;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".obj") return "obj";
  if (ext == ".gltf" || ext == ".glb") return "gltf";
  if (ext == ".ply") return "ply";
  throw InputError("unknown mesh format '" + ext + "' (expected .obj, .gltf, .glb or .ply)", path);
}
}  // namespace

std::vector<std::string> meshDependencies(const std::string& path, const std::string& format) {
  const std::string f = detectFormat(path, format);
  if (f == "obj") return io::objMaterialLibraries(path);
  if (f == "gltf") return io::gltfExternalBuffers(path);
  return {};
}

ReadMeshResult readMeshFile(const std::string& path, const io::BuildOptions& opt, Interrupter& intr,
                            const std::string& format) {
  const std::string f = detectFormat(path, format);
  io::MeshSoup soup;
  if (f == "obj") soup = io::readObj(path, intr);
  else if (f == "gltf") soup = io::readGltf(path, intr);
  else soup = readPlyFile(path);
  if (soup.trianglesRead() == 0) throw InputError("the file has no faces", path);
  ReadMeshResult r;
  r.mesh = io::buildMesh(soup, opt, r.stats, intr);
  r.materialsDefined = soup.materialsDefined;
  r.warnings = std::move(soup.warnings);
  r.dependencies = std::move(soup.dependencies);
  if (r.mesh.om().n_faces() == 0) throw InputError("every face of the mesh has zero area", path);
  return r;
}

Table readMeshStatsTable(const ReadMeshResult& r) {
  Table t;
  const auto& s = r.stats;
  t.data["faces_read"] = s.facesRead;
  t.data["triangles_read"] = s.trianglesRead;
  t.data["vertices_read"] = s.verticesRead;
  t.data["welded_vertices"] = s.weldedVertices;
  t.data["dropped_degenerate"] = s.droppedDegenerate;
  t.data["split_nonmanifold"] = s.splitNonManifold;
  t.data["duplicated_vertices"] = s.duplicatedVertices;
  t.data["faces"] = s.facesOut;
  t.data["vertices"] = s.verticesOut;
  t.data["materials"] = s.materials;
  t.data["materials_defined"] = r.materialsDefined;
  return t;
}

NodeType makeReadMeshNodeType() {
  NodeType t;
  t.name = "ReadMesh";
  t.version = 1;
  t.category = "io";
  t.doc =
      "Reads a triangle mesh with materials: OBJ+MTL (own parser; Kd/Ks/Pr or Ns→roughness/d/norm, "
      "Windows paths), glTF 2.0 .gltf/.glb (tinygltf; metallic-roughness split into diffuse/specular "
      "albedo, alphaMode, normalTexture, node transforms) or PLY (ascii/binary, lodgraph face attributes). "
      "Polygons are fan-triangulated; vertices are welded by position (UVs kept per corner) so analysis sees "
      "connectivity across UV seams (Loubet & Neyret 2017, Sec. 3); zero-area faces are dropped and "
      "non-manifold faces split off on duplicated vertices, both counted in the log and the stats table. "
      "Texture contents are not part of this node's key (BakeAttributes hashes them).";
  t.outputs = {{"mesh", "Mesh", "welded triangle mesh; per-face material and source index; materials with absolute texture paths"},
               {"stats", "Table", "counts: faces_read, triangles_read, welded_vertices, dropped_degenerate, "
                                  "split_nonmanifold, faces, vertices, materials"}};
  t.params = {
      fileParam("path", nullptr, "Mesh file (.obj, .gltf, .glb, .ply). Its MTL / .bin files are hashed too."),
      enumParam("format", "auto", {"auto", "obj", "gltf", "ply"}, "File format; auto: by extension."),
      floatParam("weld_tolerance", 1e-6, 0.0, 0.01, "fraction of the bounding-box diagonal",
                 "Vertices closer than this are merged (0: exact positions only). Safe default 1e-6."),
  };
  t.hashExtra = [](HashContext& ctx) {
    const std::string path = ctx.params().at("path").get<std::string>();
    const std::string fmt = ctx.params().value("format", std::string("auto"));
    // A missing MTL / .bin is not hashed: compute then reports it with the referencing file:line.
    for (const auto& dep : meshDependencies(path, fmt)) {
      std::error_code ec;
      if (fs::is_regular_file(dep, ec)) ctx.addFile(dep);
    }
  };
  t.compute = [](ComputeContext& ctx) {
    io::BuildOptions opt;
    opt.weldTolerance = ctx.getFloat("weld_tolerance");
    ReadMeshResult r = readMeshFile(ctx.getString("path"), opt, ctx.interrupter(), ctx.getString("format"));
    for (const auto& w : r.warnings) ctx.log().warn(w);
    const auto& s = r.stats;
    ctx.log().info("read " + std::to_string(s.facesRead) + " faces (" + std::to_string(s.trianglesRead) +
                   " triangles), " + std::to_string(s.verticesRead) + " vertices welded to " +
                   std::to_string(s.weldedVertices) + ", " + std::to_string(s.materials) + " materials");
    if (s.droppedDegenerate)
      ctx.log().warn(r.mesh.sourceName + ": dropped " + std::to_string(s.droppedDegenerate) + " zero-area faces");
    if (s.splitNonManifold)
      ctx.log().warn(r.mesh.sourceName + ": split off " + std::to_string(s.splitNonManifold) +
                     " non-manifold faces on " + std::to_string(s.duplicatedVertices) + " duplicated vertices");
    auto stats = std::make_shared<const Table>(readMeshStatsTable(r));
    ctx.output<Mesh>("mesh", std::make_shared<const Mesh>(std::move(r.mesh)));
    ctx.output<Table>("stats", stats);
  };
  return t;
}

static const bool kRegistered = registerNode(makeReadMeshNodeType());

}  // namespace lodgraph
