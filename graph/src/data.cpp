// Shared data types: Mesh, Volume, Table, FileSet, Image and their serialization.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <cmath>

#include <openvdb/io/Stream.h>

#include "lodgraph/data/connectivity.hpp"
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
Mesh::Mesh() : topo_(std::make_shared<detail::MeshTopology>()) {}
Mesh::Mesh(Mesh&& o) : Mesh(static_cast<const Mesh&>(o)) {}  // a moved-from Mesh stays a valid mesh
Mesh& Mesh::operator=(Mesh&& o) { return *this = static_cast<const Mesh&>(o); }

TriMesh& Mesh::editOm() {
  if (topo_.use_count() > 1) topo_ = std::make_shared<detail::MeshTopology>(*topo_);  // copy on write
  // Unique now: no other Mesh reads this topology (or its memo), so no lock (editing a Mesh while another
  // thread reads that same Mesh is a data race anyway).
  topo_->hashed = false;
  topo_->canonical = false;
  return topo_->om;
}

void Mesh::unshareTopology() {
  if (topo_.use_count() > 1) topo_ = std::make_shared<detail::MeshTopology>(*topo_);  // keeps `canonical`
  topo_->hashed = false;
}

TopologyHasher::TopologyHasher(size_t vertexCount, const OpenMesh::Vec3d* positions, size_t faceCount) {
  g_.add(uint64_t(vertexCount));
  if (vertexCount) g_.addRaw(positions, vertexCount * sizeof(OpenMesh::Vec3d));
  g_.add(uint64_t(faceCount));
  u_.add(uint64_t(faceCount));
}

void TopologyHasher::corners(const uint32_t* idx, const OpenMesh::Vec2f* uv, size_t n) {
  g_.addRaw(idx, n * sizeof(uint32_t));
  u_.addRaw(uv, n * sizeof(OpenMesh::Vec2f));
}

TopologyHashes TopologyHasher::digest() const { return {g_.digest(), u_.digest()}; }

namespace {
TopologyHashes computeTopologyHashes(const TriMesh& om) {
  TopologyHasher th(om.n_vertices(), om.points(), om.n_faces());
  const OpenMesh::Vec2f* tc = om.htexcoords2D();
  const auto* fst = om.property(om.face_status_pph()).data_vector().data();
  const size_t nf = om.n_faces();
  // The corners are gathered into local arrays and hashed a block of faces at a time. A call per corner (into a
  // buffer in the hasher) stored and reloaded its counter at every corner, as the hasher's address escapes: the
  // walk took 0.056 ms on oak_medium, 0.043 so.
  constexpr size_t kAhead = 16;  // the first halfedge (and its UV) of the face kAhead ahead is requested now
  constexpr size_t kBlock = 1024;  // faces
  uint32_t idx[3 * kBlock];
  OpenMesh::Vec2f uv[3 * kBlock];
  return visitKernel(om, false, [&](const auto& acc) {
    for (size_t b = 0; b < nf; b += kBlock) {
      const size_t e = std::min(nf, b + kBlock);
      size_t n = 0;
      for (size_t f = b; f < e; ++f) {
        if (f + kAhead < nf) acc.prefetchFace(f + kAhead), __builtin_prefetch(tc + acc.faceHe(f + kAhead));
        if (fst[f].deleted()) continue;
        // A triangle: no chain of next loads; the last corner is the first halfedge's from-vertex, in the same
        // edge record.
        const int32_t h0 = acc.faceHe(f), h1 = acc.next(h0), h2 = acc.prev(h0);
        idx[n] = uint32_t(acc.to(h0)), idx[n + 1] = uint32_t(acc.to(h1)), idx[n + 2] = uint32_t(acc.from(h0));
        uv[n] = tc[h0], uv[n + 1] = tc[h1], uv[n + 2] = tc[h2];
        n += 3;
      }
      th.corners(idx, uv, n);
    }
    return th.digest();
  });
}
}  // namespace

TopologyHashes Mesh::topologyHashes() const {
  std::lock_guard<std::mutex> lock(topo_->mutex);
  if (!topo_->hashed) topo_->hashes = computeTopologyHashes(topo_->om), topo_->hashed = true;
  return topo_->hashes;
}

bool Mesh::memoizedTopologyHashes(TopologyHashes* out) const {
  std::lock_guard<std::mutex> lock(topo_->mutex);
  if (topo_->hashed) *out = topo_->hashes;
  return topo_->hashed;
}

void Mesh::memoizeTopologyHashes(const TopologyHashes& h) const {
  std::lock_guard<std::mutex> lock(topo_->mutex);
  topo_->hashes = h, topo_->hashed = true;
}

TriMesh::FaceHandle Mesh::addTriangle(TriMesh::VertexHandle a, TriMesh::VertexHandle b, TriMesh::VertexHandle c) {
  // add_face(c, a, b), the face's halfedge then the one pointing to a (its corners from it: a, b, c): the call
  // TriConnectivityBuilder and deserializeMesh make for these corners, so a mesh built by addTriangle alone has
  // the records its cache round trip has (canonical, see connectivityIsCanonical) and add_face's own
  // add_face(a, b, c) would number its edges in another order.
  TriMesh& om = editOm();
  auto f = om.add_face(c, a, b);
  if (f.is_valid()) {
    TriMesh::HalfedgeHandle h = om.halfedge_handle(f);
    while (om.to_vertex_handle(h) != a) h = om.next_halfedge_handle(h);
    om.set_halfedge_handle(f, h);
    resizeAttributes();
  }
  return f;
}

namespace {
// The default per-face attributes (source: the face's own index).
constexpr Rgb kDefaultAlbedo{0.8f, 0.8f, 0.8f};
constexpr Rgb kDefaultSpecular{0.f, 0.f, 0.f};
constexpr Sggx kDefaultSggx{0.f, 0.f, 1.f, 0.f, 0.f, 0.f};
constexpr float kDefaultCoverage = 1.f;
constexpr int32_t kDefaultMaterial = -1;
constexpr uint8_t kDefaultMacro = 0;
}  // namespace

void Mesh::setDefaultAttributes(TriMesh::FaceHandle f) {
  albedo[f] = kDefaultAlbedo;
  specular[f] = kDefaultSpecular;
  sggx[f] = kDefaultSggx;
  coverage[f] = kDefaultCoverage;
  material[f] = kDefaultMaterial;
  macro[f] = kDefaultMacro;
  source[f] = f.idx();
}

void Mesh::resizeAttributes() {
  const size_t nf = om().n_faces();
  const size_t old = source.size();
  albedo.values().resize(nf, kDefaultAlbedo);
  specular.values().resize(nf, kDefaultSpecular);
  sggx.values().resize(nf, kDefaultSggx);
  coverage.values().resize(nf, kDefaultCoverage);
  material.values().resize(nf, kDefaultMaterial);
  macro.values().resize(nf, kDefaultMacro);
  source.values().resize(nf);
  for (size_t f = old; f < nf; ++f) source[f] = int32_t(f);
}

bool Mesh::attributesConsistent() const {
  const size_t nf = om().n_faces();
  return albedo.size() == nf && specular.size() == nf && sggx.size() == nf && coverage.size() == nf &&
         material.size() == nf && macro.size() == nf && source.size() == nf;
}

int64_t firstNonFiniteVertex(const TriMesh& om) {
  // inf and NaN have every exponent bit set: (u & exponent mask) + one exponent unit then carries into the sign
  // bit, for them only. An OR of that over all coordinates (four independent chains: integer adds and ORs, no
  // compare) decides; the exact search runs only when something is bad.
  const double* pts = om.n_vertices() ? om.points()->data() : nullptr;
  const size_t n3 = 3 * om.n_vertices();
  constexpr uint64_t kExp = 0x7ff0000000000000ull, kUnit = 0x0010000000000000ull;
  auto carry = [&](size_t i) {
    uint64_t u;
    std::memcpy(&u, pts + i, sizeof u);
    return (u & kExp) + kUnit;
  };
  uint64_t b0 = 0, b1 = 0, b2 = 0, b3 = 0;
  size_t i = 0;
  for (; i + 4 <= n3; i += 4) b0 |= carry(i), b1 |= carry(i + 1), b2 |= carry(i + 2), b3 |= carry(i + 3);
  for (; i < n3; ++i) b0 |= carry(i);
  const bool bad = ((b0 | b1 | b2 | b3) >> 63) != 0;
  if (bad)
    for (size_t i = 0; i < n3; ++i)
      if (!std::isfinite(pts[i])) return int64_t(i / 3);
  return -1;
}

double Mesh::faceArea(TriMesh::FaceHandle f) const {
  const TriMesh& om = this->om();
  auto h = om.halfedge_handle(f);
  auto p0 = om.point(om.from_vertex_handle(h));
  auto p1 = om.point(om.to_vertex_handle(h));
  auto p2 = om.point(om.to_vertex_handle(om.next_halfedge_handle(h)));
  return 0.5 * OpenMesh::cross(p1 - p0, p2 - p0).norm();
}

std::pair<OpenMesh::Vec3d, OpenMesh::Vec3d> Mesh::bounds() const {
  OpenMesh::Vec3d lo(0, 0, 0), hi(0, 0, 0);
  bool first = true;
  const TriMesh& om = this->om();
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
  // The topology is counted in full even when shared with other meshes (an upper bound for the cache's budget).
  const TriMesh& om = this->om();
  return om.n_vertices() * 40 + om.n_halfedges() * 28 + om.n_edges() * 1 + om.n_faces() * 66 + materials.size() * 256;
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
  if (!m.attributesConsistent())
    throw std::logic_error("serializeMesh: attribute columns do not match the face count (" + m.sourceName + ")");
  const TriMesh& om = m.om();
  w.u64(om.n_vertices());
  static_assert(sizeof(OpenMesh::Vec3d) == 3 * sizeof(double), "points are written as packed doubles");
  if (om.n_vertices()) w.raw(om.points(), om.n_vertices() * sizeof(OpenMesh::Vec3d));  // contiguous, index order
  w.u64(om.n_faces());
  // One record per face, assembled locally and appended once (same bytes as field-by-field writes).
  constexpr size_t kFaceRecord = 3 * (4 + sizeof(OpenMesh::Vec2f)) + 2 * sizeof(Rgb) + sizeof(Sggx) + 4 + 4 + 1 + 4;
  char rec[kFaceRecord];
  auto put = [](char*& p, const auto& v) {
    std::memcpy(p, &v, sizeof v);
    p += sizeof v;
  };
  for (auto f : om.faces()) {
    char* p = rec;
    auto h = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k) {
      put(p, uint32_t(om.to_vertex_handle(h).idx()));
      put(p, om.texcoord2D(h));
      h = om.next_halfedge_handle(h);
    }
    put(p, m.albedo[f]);
    put(p, m.specular[f]);
    put(p, m.sggx[f]);
    put(p, float(m.coverage[f]));
    put(p, int32_t(m.material[f]));
    put(p, uint8_t(m.macro[f]));
    put(p, int32_t(m.source[f]));
    w.raw(rec, size_t(p - rec));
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
  TriMesh& om = m->editOm();
  uint64_t nv = r.u64();
  if (nv > r.remaining() / sizeof(OpenMesh::Vec3d) || nv > uint64_t(INT32_MAX))
    throw std::runtime_error("corrupt mesh: vertex count");
  om.reserve(nv, nv * 3, nv * 2);
  for (uint64_t i = 0; i < nv; ++i) om.add_vertex(r.pod<OpenMesh::Vec3d>());
  uint64_t nf = r.u64();
  if (nf > r.remaining() / 40) throw std::runtime_error("corrupt mesh: face count");
  Rgb* al = (m->albedo.values().resize(nf), m->albedo.data());
  Rgb* sp = (m->specular.values().resize(nf), m->specular.data());
  Sggx* sg = (m->sggx.values().resize(nf), m->sggx.data());
  float* cov = (m->coverage.values().resize(nf), m->coverage.data());
  int32_t* mat = (m->material.values().resize(nf), m->material.data());
  uint8_t* mac = (m->macro.values().resize(nf), m->macro.data());
  int32_t* src = (m->source.values().resize(nf), m->source.data());
  // The topology hashes from the stream: the faces are re-added with the same corners, corner order and UVs.
  TopologyHasher th(nv, om.points(), nf);
  // Serialized meshes were valid OpenMesh meshes: faces are stored with the vertex that the face's halfedge
  // points to first, so re-adding them in order with add_face(c2, c0, c1) reproduces the same connectivity. The
  // builder computes exactly that sequence of add_face calls (lodgraph/data/connectivity.hpp) and refuses what
  // add_face would refuse (OpenMesh itself asserts on a corrupt face list: found by fuzz_cache_entry).
  TriConnectivityBuilder b(nv, nf);
  std::vector<OpenMesh::Vec2f> uvs(3 * nf);
  std::vector<uint32_t> corners(3 * nf);
  for (uint64_t i = 0; i < nf; ++i) {
    uint32_t* idx = &corners[3 * i];
    OpenMesh::Vec2f* uv = &uvs[3 * i];
    for (int k = 0; k < 3; ++k) {
      idx[k] = r.u32();
      uv[k] = r.pod<OpenMesh::Vec2f>();
      if (idx[k] >= nv) throw std::runtime_error("corrupt mesh: vertex index out of range");
    }
    if (!b.addFace(int32_t(idx[2]), int32_t(idx[0]), int32_t(idx[1])))
      throw std::runtime_error("corrupt mesh: face " + std::to_string(i) + " is not manifold");
    al[i] = r.pod<Rgb>();
    sp[i] = r.pod<Rgb>();
    sg[i] = r.pod<Sggx>();
    cov[i] = r.f32();
    mat[i] = r.pod<int32_t>();
    mac[i] = r.u8();
    src[i] = r.pod<int32_t>();
  }
  th.corners(corners.data(), uvs.data(), 3 * nf);
  b.writeTo(om);
  // Per-corner UVs: the face's halfedge points to its first stored corner (faceHalfedge: the second vertex of
  // addFace), then the next two.
  OpenMesh::Vec2f* tc = om.property(om.halfedge_texcoords2D_pph()).data_vector().data();
  for (uint64_t f = 0; f < nf; ++f) {
    int32_t h = b.faceHalfedge(f);
    for (int k = 0; k < 3; ++k) tc[h] = uvs[3 * f + k], h = b.nextHalfedge(h);
  }
  m->topo_->hashes = th.digest();
  m->topo_->hashed = true;
  m->markConnectivityCanonical();  // the builder's sequence of add_face calls over the faces in order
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
  try {
    v->metadata = nlohmann::json::parse(r.str());
  } catch (const nlohmann::json::exception& e) {  // the documented failure is std::runtime_error
    throw std::runtime_error(std::string("corrupt volume metadata: ") + e.what());
  }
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
namespace {
// Resident size estimate of a JSON value for the cache's memory budget: one json node per value plus its
// strings and keys (a walk, not a dump: manifests are tens of MB of numbers).
size_t jsonMemoryBytes(const nlohmann::json& root) {
  size_t n = 0;
  std::vector<const nlohmann::json*> stack{&root};
  while (!stack.empty()) {
    const nlohmann::json* j = stack.back();
    stack.pop_back();
    n += sizeof(nlohmann::json);
    if (j->is_string()) {
      n += j->get_ref<const std::string&>().size();
    } else if (j->is_object()) {
      for (auto it = j->begin(); it != j->end(); ++it) {
        n += it.key().size() + 64;  // map node
        stack.push_back(&it.value());
      }
    } else if (j->is_array()) {
      for (const auto& e : *j) stack.push_back(&e);
    } else if (j->is_binary()) {
      n += j->get_binary().size();
    }
  }
  return n;
}
}  // namespace

void serializeTable(const Table& t, ByteWriter& w) {
  auto cbor = nlohmann::json::to_cbor(t.data);
  w.vec(cbor);
}
namespace {
// nlohmann's CBOR reader recurses once per nesting level: a corrupt payload of nested arrays
// (0x81 0x81 ...) would overflow the stack. This SAX pass refuses more than kMaxDepth levels
// before the real parse (found by fuzz_cache_entry).
struct CborDepthCheck : nlohmann::json_sax<nlohmann::json> {
  static constexpr int kMaxDepth = 512;
  int depth = 0;
  bool tooDeep = false;
  bool open() { return !(tooDeep = ++depth > kMaxDepth); }
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return open(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return --depth, true; }
  bool start_array(std::size_t) override { return open(); }
  bool end_array() override { return --depth, true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }
};
}  // namespace

std::shared_ptr<const Table> deserializeTable(ByteReader& r) {
  auto bytes = r.vec<uint8_t>();
  auto t = std::make_shared<Table>();
  CborDepthCheck depth;
  if (!nlohmann::json::sax_parse(bytes, &depth, nlohmann::json::input_format_t::cbor))
    throw std::runtime_error(depth.tooDeep ? "corrupt table: nested too deeply" : "corrupt table: bad CBOR");
  try {
    t->data = nlohmann::json::from_cbor(bytes);
    // CBOR text strings are not checked for UTF-8 by from_cbor; dump() (memoryBytes, hashing,
    // export) would throw later, so refuse them here (found by fuzz_cache_entry).
    (void)t->data.dump();
  } catch (const nlohmann::json::exception& e) {  // the documented failure is std::runtime_error
    throw std::runtime_error(std::string("corrupt table: ") + e.what());
  }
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

// Output files: written to "<name>.tmp.<pid>.<n>" beside the destination, then renamed (atomic on
// POSIX). Temp files a killed run left for the same destination (their pid is dead) are removed first,
// so an interrupted run leaves nothing behind once the next run has written its outputs.
namespace {
void sweepOutputTemps(const std::filesystem::path& p) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string prefix = p.filename().string() + ".tmp.";
  fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::string name = it->path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    std::string rest = name.substr(prefix.size());
    char* endp = nullptr;
    long pid = std::strtol(rest.c_str(), &endp, 10);
    if (pid <= 0 || *endp != '.' || pid == long(::getpid())) continue;
    if (::kill(pid_t(pid), 0) == -1 && errno == ESRCH) {
      std::error_code rc;
      fs::remove(it->path(), rc);
    }
  }
}
}  // namespace

bool writeFileAtomic(const std::string& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  fs::path p(path);
  std::error_code ec;
  if (fs::exists(p, ec) && fs::is_regular_file(p, ec) && fs::file_size(p, ec) == bytes.size()) {
    // Unchanged output: leave the file (and its mtime) alone. One sized read, not a char-by-char copy.
    std::ifstream in(p, std::ios::binary);
    std::string cur(bytes.size(), '\0');
    if (in.read(cur.data(), std::streamsize(cur.size())) && size_t(in.gcount()) == cur.size() && cur == bytes) return false;
  }
  if (p.has_parent_path()) {
    fs::create_directories(p.parent_path(), ec);
    if (ec) throw OutputError("cannot create directory: " + ec.message(), p.parent_path().string());
  }
  sweepOutputTemps(p);
  static std::atomic<unsigned> counter{0};
  fs::path tmp = p;
  tmp += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError(std::string("cannot write: ") + std::strerror(errno), path);
  size_t done = 0;
  while (done < bytes.size()) {
    ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) {
      int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw OutputError(std::string("write failed: ") + std::strerror(err), path);
    }
    done += size_t(w);
  }
  if (::close(fd) != 0) {
    int err = errno;
    ::unlink(tmp.c_str());
    throw OutputError(std::string("write failed: ") + std::strerror(err), path);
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
                             deserializeTable, [](const Table& t) { return jsonMemoryBytes(t.data); });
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
