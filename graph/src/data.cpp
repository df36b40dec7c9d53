// Shared data types: Mesh, Volume, Table, FileSet, Image and their serialization.
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <unistd.h>

#include <openvdb/io/Stream.h>

#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/image.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/error.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph {

// ---------------------------------------------------------------------------------------------
// Mesh
Mesh::Mesh() { addProperties(); }
Mesh::Mesh(const Mesh& o) : om(o.om), materials(o.materials), colorSpace(o.colorSpace), sourceName(o.sourceName) {
  bindProperties();
}
Mesh& Mesh::operator=(const Mesh& o) {
  if (this != &o) {
    om = o.om;
    materials = o.materials;
    colorSpace = o.colorSpace;
    sourceName = o.sourceName;
    bindProperties();
  }
  return *this;
}

void Mesh::addProperties() {
  om.add_property(albedo, "lodgraph:albedo");
  om.add_property(specular, "lodgraph:specular");
  om.add_property(sggx, "lodgraph:sggx");
  om.add_property(coverage, "lodgraph:coverage");
  om.add_property(material, "lodgraph:material");
  om.add_property(macro, "lodgraph:macro");
  om.add_property(source, "lodgraph:source");
}

void Mesh::bindProperties() {
  bool ok = om.get_property_handle(albedo, "lodgraph:albedo") && om.get_property_handle(specular, "lodgraph:specular") &&
            om.get_property_handle(sggx, "lodgraph:sggx") && om.get_property_handle(coverage, "lodgraph:coverage") &&
            om.get_property_handle(material, "lodgraph:material") && om.get_property_handle(macro, "lodgraph:macro") &&
            om.get_property_handle(source, "lodgraph:source");
  if (!ok) addProperties();
}

TriMesh::FaceHandle Mesh::addTriangle(TriMesh::VertexHandle a, TriMesh::VertexHandle b, TriMesh::VertexHandle c) {
  auto f = om.add_face(a, b, c);
  if (f.is_valid()) setDefaultAttributes(f);
  return f;
}

void Mesh::setDefaultAttributes(TriMesh::FaceHandle f) {
  om.property(albedo, f) = {0.8f, 0.8f, 0.8f};
  om.property(specular, f) = {0.f, 0.f, 0.f};
  om.property(sggx, f) = {0.f, 0.f, 1.f, 0.f, 0.f, 0.f};
  om.property(coverage, f) = 1.f;
  om.property(material, f) = -1;
  om.property(macro, f) = 0;
  om.property(source, f) = f.idx();
}

double Mesh::faceArea(TriMesh::FaceHandle f) const {
  auto h = om.halfedge_handle(f);
  auto p0 = om.point(om.from_vertex_handle(h));
  auto p1 = om.point(om.to_vertex_handle(h));
  auto p2 = om.point(om.to_vertex_handle(om.next_halfedge_handle(h)));
  return 0.5 * OpenMesh::cross(p1 - p0, p2 - p0).norm();
}

std::pair<OpenMesh::Vec3d, OpenMesh::Vec3d> Mesh::bounds() const {
  OpenMesh::Vec3d lo(0, 0, 0), hi(0, 0, 0);
  bool first = true;
  for (auto v : om.vertices()) {
    auto p = om.point(v);
    if (first) {
      lo = hi = p;
      first = false;
    } else {
      lo.minimize(p);
      hi.maximize(p);
    }
  }
  return {lo, hi};
}

size_t Mesh::memoryBytes() const {
  return om.n_vertices() * 64 + om.n_halfedges() * 40 + om.n_faces() * 80 + materials.size() * 256;
}

Sggx surfaceSggx(const OpenMesh::Vec3d& n0, double alpha, double eps) {
  OpenMesh::Vec3d n = n0;
  double len = n.norm();
  if (len > 0) n /= len; else n = {0, 0, 1};
  double a2 = alpha * alpha;
  auto S = [&](int i, int j) { return n[i] * n[j] + a2 * ((i == j ? 1.0 : 0.0) - n[i] * n[j]) + (i == j ? eps : 0.0); };
  return {float(S(0, 0)), float(S(1, 1)), float(S(2, 2)), float(S(0, 1)), float(S(0, 2)), float(S(1, 2))};
}

namespace {
constexpr uint32_t kMeshFormat = 1;

void writeTex(ByteWriter& w, const TextureRef& t) {
  w.str(t.path);
  w.str(t.colorSpace);
}
TextureRef readTex(ByteReader& r) {
  TextureRef t;
  t.path = r.str();
  t.colorSpace = r.str();
  return t;
}
}  // namespace

void serializeMesh(const Mesh& m, ByteWriter& w) {
  w.u32(kMeshFormat);
  w.str(m.colorSpace);
  w.str(m.sourceName);
  w.u64(m.materials.size());
  for (auto& mt : m.materials) {
    w.str(mt.name);
    w.pod(mt.diffuse);
    w.pod(mt.specular);
    w.f32(mt.roughness);
    w.f32(mt.opacity);
    w.f32(mt.alphaCutoff);
    w.u8(mt.doubleSided);
    for (auto* t : {&mt.diffuseMap, &mt.specularMap, &mt.roughnessMap, &mt.alphaMap, &mt.normalMap}) writeTex(w, *t);
    w.str(mt.location);
  }
  // Vertices are written in index order; deleted elements must have been garbage collected.
  const TriMesh& om = m.om;
  w.u64(om.n_vertices());
  for (auto v : om.vertices()) w.pod(om.point(v));
  w.u64(om.n_faces());
  for (auto f : om.faces()) {
    auto h = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k) {
      w.u32(uint32_t(om.to_vertex_handle(h).idx()));
      w.pod(om.texcoord2D(h));
      h = om.next_halfedge_handle(h);
    }
    w.pod(om.property(m.albedo, f));
    w.pod(om.property(m.specular, f));
    w.pod(om.property(m.sggx, f));
    w.f32(om.property(m.coverage, f));
    w.pod(om.property(m.material, f));
    w.u8(om.property(m.macro, f));
    w.pod(om.property(m.source, f));
  }
}

std::shared_ptr<const Mesh> deserializeMesh(ByteReader& r) {
  if (r.u32() != kMeshFormat) throw std::runtime_error("unsupported mesh format");
  auto m = std::make_shared<Mesh>();
  m->colorSpace = r.str();
  m->sourceName = r.str();
  uint64_t nm = r.u64();
  if (nm > r.remaining()) throw std::runtime_error("corrupt mesh: material count");
  for (uint64_t i = 0; i < nm; ++i) {
    Material mt;
    mt.name = r.str();
    mt.diffuse = r.pod<Rgb>();
    mt.specular = r.pod<Rgb>();
    mt.roughness = r.f32();
    mt.opacity = r.f32();
    mt.alphaCutoff = r.f32();
    mt.doubleSided = r.u8();
    for (auto* t : {&mt.diffuseMap, &mt.specularMap, &mt.roughnessMap, &mt.alphaMap, &mt.normalMap}) *t = readTex(r);
    mt.location = r.str();
    m->materials.push_back(std::move(mt));
  }
  TriMesh& om = m->om;
  uint64_t nv = r.u64();
  if (nv > r.remaining() / sizeof(OpenMesh::Vec3d)) throw std::runtime_error("corrupt mesh: vertex count");
  om.reserve(nv, nv * 3, nv * 2);
  for (uint64_t i = 0; i < nv; ++i) om.add_vertex(r.pod<OpenMesh::Vec3d>());
  uint64_t nf = r.u64();
  if (nf > r.remaining() / 40) throw std::runtime_error("corrupt mesh: face count");
  for (uint64_t i = 0; i < nf; ++i) {
    uint32_t idx[3];
    OpenMesh::Vec2f uv[3];
    for (int k = 0; k < 3; ++k) {
      idx[k] = r.u32();
      uv[k] = r.pod<OpenMesh::Vec2f>();
      if (idx[k] >= nv) throw std::runtime_error("corrupt mesh: vertex index out of range");
    }
    // Serialized meshes were valid OpenMesh meshes: faces are stored with the vertex that the face's
    // halfedge points to first, so re-adding them in order reproduces the same connectivity.
    auto f = om.add_face(om.vertex_handle(idx[2]), om.vertex_handle(idx[0]), om.vertex_handle(idx[1]));
    if (!f.is_valid()) throw std::runtime_error("corrupt mesh: face " + std::to_string(i) + " is not manifold");
    // Restore per-corner UVs: find the halfedge pointing to idx[0].
    auto h = om.halfedge_handle(f);
    while (om.to_vertex_handle(h).idx() != int(idx[0])) h = om.next_halfedge_handle(h);
    om.set_halfedge_handle(f, h);
    for (int k = 0; k < 3; ++k) {
      om.set_texcoord2D(h, uv[k]);
      h = om.next_halfedge_handle(h);
    }
    om.property(m->albedo, f) = r.pod<Rgb>();
    om.property(m->specular, f) = r.pod<Rgb>();
    om.property(m->sggx, f) = r.pod<Sggx>();
    om.property(m->coverage, f) = r.f32();
    om.property(m->material, f) = r.pod<int32_t>();
    om.property(m->macro, f) = r.u8();
    om.property(m->source, f) = r.pod<int32_t>();
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
// Volume
void ensureOpenVdbInitialized() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::GridBase::ConstPtr Volume::find(const std::string& name) const {
  for (auto& g : grids)
    if (g && g->getName() == name) return g;
  return nullptr;
}

size_t Volume::voxelCount() const {
  auto g = find("density");
  if (!g && !grids.empty()) g = grids.front();
  return g ? size_t(g->activeVoxelCount()) : 0;
}

size_t Volume::memoryBytes() const {
  size_t n = 0;
  for (auto& g : grids)
    if (g) n += g->memUsage();
  return n;
}

std::string volumeToVdbBytes(const Volume& v) {
  ensureOpenVdbInitialized();
  std::ostringstream os(std::ios_base::binary);
  openvdb::MetaMap meta;
  for (auto& [k, val] : v.metadata.items()) {
    if (val.is_string()) meta.insertMeta(k, openvdb::StringMetadata(val.get<std::string>()));
    else if (val.is_number_integer()) meta.insertMeta(k, openvdb::Int64Metadata(val.get<int64_t>()));
    else if (val.is_number()) meta.insertMeta(k, openvdb::DoubleMetadata(val.get<double>()));
    else if (val.is_boolean()) meta.insertMeta(k, openvdb::BoolMetadata(val.get<bool>()));
    else meta.insertMeta(k, openvdb::StringMetadata(val.dump()));
  }
  openvdb::io::Stream(os).write(v.grids, meta);
  std::string b = os.str();
  // OpenVDB writes a random archive UUID into every stream header; replace it with one derived from
  // the other bytes so equal volumes give equal bytes (cache keys, byte-identical outputs).
  // Header: magic (8) + file version (4) + library major/minor (8) + "has grid offsets" (1), then
  // the UUID as 36 ASCII characters (8-4-4-4-12 hex digits).
  constexpr size_t kUuidAt = 21, kUuidLen = 36;
  bool isUuid = b.size() >= kUuidAt + kUuidLen;
  for (size_t i = 0; isUuid && i < kUuidLen; ++i) {
    char c = b[kUuidAt + i];
    bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    isUuid = dash ? c == '-' : std::isxdigit(static_cast<unsigned char>(c)) != 0;
  }
  if (!isUuid) throw std::runtime_error("unexpected OpenVDB stream header (archive UUID not found)");
  std::string hex = hashBytes(b.substr(0, kUuidAt) + b.substr(kUuidAt + kUuidLen)).hex();
  b.replace(kUuidAt, kUuidLen, hex.substr(0, 8) + "-" + hex.substr(8, 4) + "-" + hex.substr(12, 4) + "-" + hex.substr(16, 4) +
                                   "-" + hex.substr(20, 12));
  return b;
}

void serializeVolume(const Volume& v, ByteWriter& w) {
  w.str(v.metadata.dump());
  w.str(volumeToVdbBytes(v));
}

std::shared_ptr<const Volume> deserializeVolume(ByteReader& r) {
  ensureOpenVdbInitialized();
  auto v = std::make_shared<Volume>();
  v->metadata = nlohmann::json::parse(r.str());
  std::string bytes = r.str();
  std::istringstream is(bytes, std::ios_base::binary);
  try {
    openvdb::io::Stream s(is);
    auto grids = s.getGrids();
    if (grids) v->grids = *grids;
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("corrupt volume: ") + e.what());
  }
  return v;
}

// ---------------------------------------------------------------------------------------------
// Table, FileSet, Image
void serializeTable(const Table& t, ByteWriter& w) {
  auto cbor = nlohmann::json::to_cbor(t.data);
  w.vec(cbor);
}
std::shared_ptr<const Table> deserializeTable(ByteReader& r) {
  auto bytes = r.vec<uint8_t>();
  auto t = std::make_shared<Table>();
  t->data = nlohmann::json::from_cbor(bytes);
  return t;
}

void serializeFileSet(const FileSet& f, ByteWriter& w) {
  w.u64(f.files.size());
  for (auto& x : f.files) {
    w.str(x.path);
    w.str(x.bytes);
  }
}
std::shared_ptr<const FileSet> deserializeFileSet(ByteReader& r) {
  auto f = std::make_shared<FileSet>();
  uint64_t n = r.u64();
  if (n > r.remaining()) throw std::runtime_error("corrupt file set");
  for (uint64_t i = 0; i < n; ++i) {
    OutputFile o;
    o.path = r.str();
    o.bytes = r.str();
    f->files.push_back(std::move(o));
  }
  return f;
}

bool writeFileAtomic(const std::string& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  fs::path p(path);
  std::error_code ec;
  if (fs::exists(p, ec) && fs::is_regular_file(p, ec) && fs::file_size(p, ec) == bytes.size()) {
    std::ifstream in(p, std::ios::binary);
    std::string cur((std::istreambuf_iterator<char>(in)), {});
    if (cur == bytes) return false;
  }
  if (p.has_parent_path()) {
    fs::create_directories(p.parent_path(), ec);
    if (ec) throw OutputError("cannot create directory: " + ec.message(), p.parent_path().string());
  }
  static std::atomic<unsigned> counter{0};
  fs::path tmp = p;
  tmp += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw OutputError("cannot open for writing", tmp.string());
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      fs::remove(tmp, ec);
      throw OutputError("write failed (disk full?)", path);
    }
  }
  fs::rename(tmp, p, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw OutputError("cannot rename into place: " + ec.message(), path);
  }
  return true;
}

void serializeImage(const Image& im, ByteWriter& w) {
  w.u32(uint32_t(im.width));
  w.u32(uint32_t(im.height));
  w.u32(uint32_t(im.channels));
  w.u64(im.channelNames.size());
  for (auto& c : im.channelNames) w.str(c);
  w.str(im.colorSpace);
  w.vec(im.pixels);
}
std::shared_ptr<const Image> deserializeImage(ByteReader& r) {
  auto im = std::make_shared<Image>();
  im->width = int(r.u32());
  im->height = int(r.u32());
  im->channels = int(r.u32());
  uint64_t nc = r.u64();
  if (nc > 64) throw std::runtime_error("corrupt image");
  for (uint64_t i = 0; i < nc; ++i) im->channelNames.push_back(r.str());
  im->colorSpace = r.str();
  im->pixels = r.vec<float>();
  if (im->pixels.size() != size_t(im->width) * im->height * im->channels) throw std::runtime_error("corrupt image: size");
  return im;
}

void serializeFaceData(const FaceData& d, ByteWriter& w) {
  w.str(d.name);
  w.u32(uint32_t(d.components));
  w.vec(d.values);
}
std::shared_ptr<const FaceData> deserializeFaceData(ByteReader& r) {
  auto d = std::make_shared<FaceData>();
  d->name = r.str();
  d->components = int(r.u32());
  d->values = r.vec<float>();
  if (d->components <= 0 || d->values.size() % d->components) throw std::runtime_error("corrupt face data");
  return d;
}

// ---------------------------------------------------------------------------------------------
void registerCoreValueTypes() {
  static std::once_flag once;
  std::call_once(once, [] {
    registerValueType<Mesh>("Triangle mesh with per-corner UVs and per-face reflectance attributes (albedo, specular, "
                            "SGGX, coverage, material, macro flag, source face).",
                            serializeMesh, deserializeMesh, [](const Mesh& m) { return m.memoryBytes(); });
    registerValueType<Volume>("Sparse OpenVDB grids (density, albedo, specular_albedo, sggx_diag, sggx_offdiag) "
                              "sharing one transform.",
                              serializeVolume, deserializeVolume, [](const Volume& v) { return v.memoryBytes(); });
    registerValueType<Table>("Structured data (JSON): statistics, per-face debug fields, manifests.", serializeTable,
                             deserializeTable, [](const Table& t) { return t.data.dump().size(); });
    registerValueType<FileSet>("Output files (path + bytes), written atomically by the engine after a successful run.",
                               serializeFileSet, deserializeFileSet, [](const FileSet& f) {
                                 size_t n = 0;
                                 for (auto& x : f.files) n += x.bytes.size() + x.path.size();
                                 return n;
                               });
    registerValueType<FaceData>("Named per-face float arrays aligned with a mesh's faces (e.g. coverage).",
                                serializeFaceData, deserializeFaceData,
                                [](const FaceData& d) { return d.values.size() * sizeof(float); });
    registerValueType<Image>("Float image, interleaved channels.", serializeImage, deserializeImage,
                             [](const Image& i) { return i.pixels.size() * sizeof(float); });
  });
}

}  // namespace lodgraph
