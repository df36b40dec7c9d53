// Shared data types: serialization round trips, determinism of the bytes the cache keys on.
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <sys/mman.h>

#define XXH_INLINE_ALL
#include <xxhash.h>  // the oracle of Data.HasherDispatchedAndInlinePathsAgree

#include "classify/MacroSurfaces.hpp"
#include "io/ReadMesh.hpp"
#include "render/render_core.hpp"
#include "voxel/Voxelize.hpp"
#include "lodgraph/data/connectivity.hpp"
#include "lodgraph/lodgraph.hpp"
#include "mesh_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {
std::shared_ptr<Volume> sampleVolume() {
  ensureOpenVdbInitialized();
  auto v = std::make_shared<Volume>();
  auto g = openvdb::FloatGrid::create(0.f);
  g->setName("density");
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
  for (int i = 0; i < 50; ++i) g->tree().setValue(openvdb::Coord(i, 2 * i, -i), float(i) * 0.5f);
  v->grids.push_back(g);
  v->metadata = {{"lod", 2}, {"resolution", 0.25}, {"color_space", "ACEScg"}};
  return v;
}
}  // namespace

TEST(Data, VolumeBytesAreDeterministicAndLoadable) {
  auto v = sampleVolume();
  std::string a = volumeToVdbBytes(*v), b = volumeToVdbBytes(*v);
  EXPECT_EQ(a, b);  // OpenVDB's random archive UUID is replaced by a content-derived one
  std::istringstream is(a, std::ios::binary);
  openvdb::io::Stream s(is);
  auto grids = s.getGrids();
  ASSERT_EQ(grids->size(), 1u);
  auto g = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
  EXPECT_EQ(g->activeVoxelCount(), 50);  // setValue activates, even at the background value
  EXPECT_FLOAT_EQ(g->tree().getValue(openvdb::Coord(10, 20, -10)), 5.f);
  EXPECT_EQ(s.getMetadata()->metaValue<int64_t>("lod"), 2);
  // And the serialized value round-trips to the same bytes.
  ByteWriter w1, w2;
  serializeVolume(*v, w1);
  ByteReader r(w1.bytes());
  auto back = deserializeVolume(r);
  serializeVolume(*back, w2);
  EXPECT_EQ(w1.bytes(), w2.bytes());
}

TEST(Data, MeshRoundTripKeepsCornersAndAttributes) {
  Mesh m;
  std::vector<TriMesh::VertexHandle> v;
  for (int i = 0; i < 5; ++i) v.push_back(m.editOm().add_vertex({double(i % 3), double(i / 3), 0.1 * i}));
  auto f0 = m.addTriangle(v[0], v[1], v[3]);
  auto f1 = m.addTriangle(v[1], v[4], v[3]);
  auto f2 = m.addTriangle(v[1], v[2], v[4]);
  int k = 0;
  for (auto f : {f0, f1, f2}) {
    for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, {float(k++) * 0.1f, float(f.idx())});
    m.albedo[f] = {0.1f * f.idx(), 0.2f, 0.3f};
    m.macro[f] = uint8_t(f.idx() % 2);
    m.source[f] = 100 + f.idx();
  }
  m.materials.push_back(Material{});
  m.materials[0].name = "bark";
  m.colorSpace = "ACEScg";
  ByteWriter w;
  serializeMesh(m, w);
  ByteReader r(w.bytes());
  auto back = deserializeMesh(r);
  ASSERT_EQ(back->faceCount(), 3u);
  for (auto f : back->om().faces()) {
    auto fo = m.om().face_handle(f.idx());
    auto ho = m.om().halfedge_handle(fo);
    auto hb = back->om().halfedge_handle(f);
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(m.om().to_vertex_handle(ho).idx(), back->om().to_vertex_handle(hb).idx());
      EXPECT_EQ(m.om().texcoord2D(ho), back->om().texcoord2D(hb));
      ho = m.om().next_halfedge_handle(ho);
      hb = back->om().next_halfedge_handle(hb);
    }
    EXPECT_EQ(back->albedo[f], m.albedo[fo]);
    EXPECT_EQ(back->macro[f], m.macro[fo]);
    EXPECT_EQ(back->source[f], m.source[fo]);
  }
  EXPECT_EQ(back->materials, m.materials);
  EXPECT_EQ(back->colorSpace, "ACEScg");
  // Truncations are detected, never read past the end.
  for (size_t n = 0; n < w.bytes().size(); n += 7) {
    ByteReader tr(std::string_view(w.bytes()).substr(0, n));
    EXPECT_ANY_THROW(deserializeMesh(tr)) << n;
  }
}

// A small mesh with distinct positions, corner UVs and attributes (5 vertices, 3 faces).
Mesh smallMesh() {
  Mesh m;
  std::vector<TriMesh::VertexHandle> v;
  for (int i = 0; i < 5; ++i) v.push_back(m.editOm().add_vertex({double(i % 3), double(i / 3), 0.1 * i}));
  m.addTriangle(v[0], v[1], v[3]);
  m.addTriangle(v[1], v[4], v[3]);
  m.addTriangle(v[1], v[2], v[4]);
  int k = 0;
  for (auto f : m.om().faces()) {
    for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, {float(k++) * 0.1f, float(f.idx())});
    m.albedo[f] = {0.1f * f.idx(), 0.2f, 0.3f};
  }
  return m;
}

// TopologyHashes by their definition (mesh.hpp), written out with the Hasher: the oracle.
TopologyHashes hashesByDefinition(const TriMesh& om) {
  Hasher g, u;
  g.add(uint64_t(om.n_vertices()));
  for (auto vh : om.vertices()) g.addRaw(om.point(vh).data(), 3 * sizeof(double));
  g.add(uint64_t(om.n_faces()));
  u.add(uint64_t(om.n_faces()));
  for (auto f : om.faces()) {
    auto h = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k, h = om.next_halfedge_handle(h)) {
      const uint32_t to = uint32_t(om.to_vertex_handle(h).idx());
      g.addRaw(&to, 4);
      u.addRaw(om.texcoord2D(h).data(), 2 * sizeof(float));
    }
  }
  return {g.digest(), u.digest()};
}

// Copy-on-write topology: a copy shares it, editOm() unshares it, the attribute columns are per Mesh.
TEST(Data, MeshCopySharesTopologyUntilEdited) {
  Mesh a = smallMesh();
  Mesh b = a;
  EXPECT_TRUE(b.sharesTopologyWith(a));
  b.albedo[TriMesh::FaceHandle(0)] = {1.f, 0.f, 0.f};  // attributes: no unsharing, no effect on a
  EXPECT_TRUE(b.sharesTopologyWith(a));
  EXPECT_EQ(a.albedo[TriMesh::FaceHandle(0)], (Rgb{0.f, 0.2f, 0.3f}));
  const auto v0 = TriMesh::VertexHandle(0);
  const auto before = a.om().point(v0);
  b.editOm().set_point(v0, {7, 8, 9});
  EXPECT_FALSE(b.sharesTopologyWith(a));
  EXPECT_EQ(a.om().point(v0), before);
  EXPECT_EQ(b.om().point(v0), OpenMesh::Vec3d(7, 8, 9));
  // A unique topology is edited in place (no copy).
  const TriMesh* where = &b.om();
  b.editOm().set_point(v0, {1, 2, 3});
  EXPECT_EQ(&b.om(), where);
  // Columns: a Mesh copy copies them (its own, safe to access from many threads); share() shares without a
  // copy, and the first non-const access of a shared column makes its values its own.
  Mesh d = a;
  EXPECT_FALSE(d.albedo.sharesWith(a.albedo));
  EXPECT_EQ(d.albedo, a.albedo);
  d.albedo.share(a.albedo), d.sggx.share(a.sggx);
  EXPECT_TRUE(d.albedo.sharesWith(a.albedo));
  const Mesh& cd = d;
  (void)cd.albedo[size_t(0)];  // const reads never unshare
  EXPECT_TRUE(d.albedo.sharesWith(a.albedo));
  d.albedo[TriMesh::FaceHandle(1)] = {0.5f, 0.5f, 0.5f};
  EXPECT_FALSE(d.albedo.sharesWith(a.albedo));
  EXPECT_TRUE(d.sggx.sharesWith(a.sggx));
  EXPECT_EQ(a.albedo[TriMesh::FaceHandle(1)], (Rgb{0.1f, 0.2f, 0.3f}));
  EXPECT_EQ(d.albedo[TriMesh::FaceHandle(1)], (Rgb{0.5f, 0.5f, 0.5f}));
  // A moved-from mesh stays a valid (equal) mesh; assignment shares.
  Mesh c = std::move(b);
  EXPECT_EQ(c.om().point(v0), OpenMesh::Vec3d(1, 2, 3));
  EXPECT_EQ(b.faceCount(), 3u);
  a = c;
  EXPECT_TRUE(a.sharesTopologyWith(c));
  a.shareTopology(b);
  EXPECT_TRUE(a.sharesTopologyWith(b));
}

// The hash walk over a mesh of several of its blocks of faces (1024), the last one partial, with distinct corner
// UVs: equal to the definition, also with deleted faces in the first and last blocks and at a block's edge (the
// walk skips them), and after a cache round trip.
TEST(Data, MeshTopologyHashesOverBlocksAndDeletedFaces) {
  Mesh m;
  const int n = 30;  // 30 x 30 quads: 1,800 triangles
  std::vector<TriMesh::VertexHandle> v;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) v.push_back(m.editOm().add_vertex({double(i), double(j), 0.01 * ((i * 7 + j * 3) % 5)}));
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      auto at = [&](int a, int b) { return v[size_t(b * (n + 1) + a)]; };
      m.addTriangle(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      m.addTriangle(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  ASSERT_EQ(m.faceCount(), 1800u);
  int k = 0;
  for (auto f : m.om().faces())
    for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, {float(k++) * 1e-3f, float(f.idx() % 17)});
  const TopologyHashes all = m.topologyHashes();
  EXPECT_EQ(all, hashesByDefinition(m.om()));
  ByteWriter w;
  serializeMesh(m, w);
  ByteReader r(w.bytes());
  EXPECT_EQ(deserializeMesh(r)->topologyHashes(), all);
  Mesh holes = m;
  for (int f : {0, 5, 1023, 1024, 1799}) holes.editOm().delete_face(TriMesh::FaceHandle(f), false);
  const TopologyHashes h = holes.topologyHashes();
  EXPECT_EQ(h, hashesByDefinition(holes.om()));
  EXPECT_NE(h.geometry, all.geometry);
  EXPECT_NE(h.uv, all.uv);
}

// The memoized hashes equal the definition, follow edits (editOm drops them) and come out of deserializeMesh
// equal to a recomputation; geometry and UVs are hashed apart.
TEST(Data, MeshTopologyHashesMemoizedAndCorrect) {
  Mesh m = smallMesh();
  const TopologyHashes h0 = m.topologyHashes();
  EXPECT_EQ(h0, hashesByDefinition(m.om()));
  EXPECT_EQ(m.topologyHashes(), h0);  // memoized value
  Mesh shared = m;
  EXPECT_EQ(shared.topologyHashes(), h0);
  // A UV edit changes the uv hash only; a position edit the geometry hash only.
  Mesh uvEdit = m;
  uvEdit.editOm().set_texcoord2D(TriMesh::HalfedgeHandle(0), {0.5f, 0.25f});
  EXPECT_EQ(uvEdit.topologyHashes(), hashesByDefinition(uvEdit.om()));
  EXPECT_EQ(uvEdit.topologyHashes().geometry, h0.geometry);
  EXPECT_NE(uvEdit.topologyHashes().uv, h0.uv);
  Mesh moved = m;
  moved.editOm().set_point(TriMesh::VertexHandle(4), {0, 0, 1});
  EXPECT_NE(moved.topologyHashes().geometry, h0.geometry);
  EXPECT_EQ(moved.topologyHashes().uv, h0.uv);
  // In place: hash, then edit the unique topology: the memo is dropped, not stale.
  (void)moved.topologyHashes();
  moved.editOm().set_point(TriMesh::VertexHandle(4), {0, 0, 2});
  EXPECT_EQ(moved.topologyHashes(), hashesByDefinition(moved.om()));
  // Attributes are not part of the topology hashes.
  Mesh attrs = m;
  attrs.albedo[TriMesh::FaceHandle(1)] = {0.f, 0.f, 0.f};
  EXPECT_EQ(attrs.topologyHashes(), h0);
  // deserializeMesh computes them from the stream (re-added faces: other edge numbering, same corners).
  for (const Mesh* src : {&m, &uvEdit, &moved}) {
    ByteWriter w;
    serializeMesh(*src, w);
    ByteReader r(w.bytes());
    auto back = deserializeMesh(r);
    EXPECT_EQ(back->topologyHashes(), src->topologyHashes());
    EXPECT_EQ(back->topologyHashes(), hashesByDefinition(back->om()));
  }
  // Attribute columns out of step with the faces are refused by serialization, not written.
  Mesh broken = m;
  broken.coverage.values().pop_back();
  EXPECT_FALSE(broken.attributesConsistent());
  ByteWriter w;
  EXPECT_THROW(serializeMesh(broken, w), std::logic_error);
  // resizeAttributes gives faces added through editOm() the default attributes (source = own index).
  Mesh grown = m;
  grown.editOm().add_face(TriMesh::VertexHandle(0), TriMesh::VertexHandle(3), TriMesh::VertexHandle(4));
  EXPECT_FALSE(grown.attributesConsistent());
  grown.resizeAttributes();
  ASSERT_TRUE(grown.attributesConsistent());
  EXPECT_EQ(grown.source[size_t(3)], 3);
  EXPECT_EQ(grown.coverage[size_t(3)], 1.f);
  EXPECT_EQ(grown.albedo[size_t(0)], m.albedo[size_t(0)]);
}

// The Mesh value's bytes follow the documented layout exactly (cache entries written by older builds
// stay readable, and cache keys stay stable): an independent field-by-field writer of the format is the
// oracle. Every field gets a distinct value, so a field written out of place or twice changes the bytes.
TEST(Data, MeshBytesFollowTheFieldByFieldLayout) {
  Mesh m;
  std::vector<TriMesh::VertexHandle> v;
  for (int i = 0; i < 6; ++i) v.push_back(m.editOm().add_vertex({0.5 * i, double(i % 2) - 0.25 * i, 1.0 / (i + 1)}));
  m.addTriangle(v[0], v[1], v[2]);
  m.addTriangle(v[2], v[1], v[3]);
  m.addTriangle(v[3], v[4], v[5]);
  int k = 0;
  for (auto f : m.om().faces()) {
    const int i = f.idx();
    for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, {0.125f * float(k), -0.5f * float(k++)});
    m.albedo[f] = {0.1f + i, 0.2f + i, 0.3f + i};
    m.specular[f] = {0.01f * i, 0.02f, 0.03f};
    m.sggx[f] = {1.f + i, 2.f, 3.f, 0.4f, -0.5f, 0.6f * i};
    m.coverage[f] = 0.25f * float(i + 1);
    m.material[f] = i - 1;
    m.macro[f] = uint8_t(i % 2);
    m.source[f] = 1000 + 7 * i;
  }
  m.materials.resize(2);
  m.materials[0].name = "bark";
  m.materials[0].diffuseMap = {"/a/bark.png", "srgb_tx"};
  m.materials[1].name = "leaf";
  m.materials[1].alphaCutoff = 0.5f;
  m.materials[1].location = "x.mtl:3";
  m.colorSpace = "lin_rec709";
  m.sourceName = "test";

  ByteWriter e;  // the oracle: the format, one field at a time
  e.u32(1);
  e.str(m.colorSpace);
  e.str(m.sourceName);
  e.u64(m.materials.size());
  for (auto& mt : m.materials) {
    e.str(mt.name);
    e.pod(mt.diffuse);
    e.pod(mt.specular);
    e.f32(mt.roughness);
    e.f32(mt.opacity);
    e.f32(mt.alphaCutoff);
    e.u8(mt.doubleSided);
    for (auto* t : {&mt.diffuseMap, &mt.specularMap, &mt.roughnessMap, &mt.alphaMap, &mt.normalMap}) {
      e.str(t->path);
      e.str(t->colorSpace);
    }
    e.str(mt.location);
  }
  e.u64(m.om().n_vertices());
  for (auto vh : m.om().vertices())
    for (int c = 0; c < 3; ++c) e.f64(m.om().point(vh)[c]);
  e.u64(m.om().n_faces());
  for (auto f : m.om().faces()) {
    auto h = m.om().halfedge_handle(f);
    for (int c = 0; c < 3; ++c) {
      e.u32(uint32_t(m.om().to_vertex_handle(h).idx()));
      e.f32(m.om().texcoord2D(h)[0]);
      e.f32(m.om().texcoord2D(h)[1]);
      h = m.om().next_halfedge_handle(h);
    }
    for (float x : m.albedo[f]) e.f32(x);
    for (float x : m.specular[f]) e.f32(x);
    for (float x : m.sggx[f]) e.f32(x);
    e.f32(m.coverage[f]);
    e.pod(int32_t(m.material[f]));
    e.u8(m.macro[f]);
    e.pod(int32_t(m.source[f]));
  }
  ByteWriter w;
  serializeMesh(m, w);
  EXPECT_EQ(w.bytes().size(), e.bytes().size());
  EXPECT_TRUE(w.bytes() == e.bytes());
  // Reading and writing again reproduces the bytes (corners, attributes, order).
  ByteReader r(w.bytes());
  auto back = deserializeMesh(r);
  EXPECT_EQ(r.remaining(), 0u);
  ByteWriter w2;
  serializeMesh(*back, w2);
  EXPECT_TRUE(w2.bytes() == w.bytes());
}

TEST(Data, HasherSeparatesFieldsAndMatchesOneShot) {
  Hasher a, b;
  a.add(std::string_view("ab")).add(std::string_view("c"));
  b.add(std::string_view("a")).add(std::string_view("bc"));
  EXPECT_FALSE(a.digest() == b.digest());
  EXPECT_EQ(hashBytes("hello").hex().size(), 32u);
  EXPECT_EQ(Hash128::fromHex(hashBytes("hello").hex()), hashBytes("hello"));
  EXPECT_FALSE(hashBytes("hello") == hashBytes("hellp"));
}

// Large inputs go through libxxhash's dispatched (vector) code, short ones inline (hash.cpp): both paths and
// any mix of them in one stream give the XXH3 digest of the same bytes. Fails if the state were handed between
// mismatched implementations, or if one path hashed differently.
TEST(Data, HasherDispatchedAndInlinePathsAgree) {
  std::mt19937_64 rng(7);
  std::string bytes(300001, '\0');
  for (char& c : bytes) c = char(rng());
  Hasher small, mixed, big;
  for (size_t o = 0; o < bytes.size(); o += 17) small.addRaw(bytes.data() + o, std::min<size_t>(17, bytes.size() - o));
  const size_t sizes[] = {5, 4096, 1023, 1024, 70000, 1, 33333};
  for (size_t o = 0, i = 0; o < bytes.size(); ++i) {
    const size_t n = std::min(sizes[i % 7], bytes.size() - o);
    mixed.addRaw(bytes.data() + o, n), o += n;
  }
  big.addRaw(bytes.data(), bytes.size());
  EXPECT_EQ(small.digest(), big.digest());
  EXPECT_EQ(mixed.digest(), big.digest());
  EXPECT_EQ(hashBytes(bytes), big.digest());  // one-shot = streaming (XXH3's definition)
  EXPECT_EQ(hashBytes(bytes.substr(0, 1000)), Hasher().addRaw(bytes.data(), 1000).digest());
  EXPECT_NE(hashBytes(bytes), hashBytes(bytes.substr(1)));
  // Oracle: xxhash's inlined code compiled into this test (the baseline path, not the library's dispatch).
  const XXH128_hash_t ref = XXH3_128bits(bytes.data(), bytes.size());
  EXPECT_EQ(big.digest(), (Hash128{ref.low64, ref.high64}));
  for (size_t n : {size_t(1000), size_t(1024), bytes.size()})  // hash64 (cache entry checksums), both sides of 1 KiB
    EXPECT_EQ(hash64(std::string_view(bytes.data(), n)), XXH3_64bits(bytes.data(), n)) << n;
  test::TempDir dir;
  const std::string file = dir / "bytes.bin";
  { std::ofstream(file, std::ios::binary) << bytes; }
  EXPECT_EQ(hashFile(file), big.digest());
}

namespace {
// deserializeMesh(serializeMesh(m)) against the oracle: OpenMesh's own add_face sequence over m's faces.
void expectCacheRoundTripEqualsAddFace(const Mesh& m, const std::string& what) {
  const std::string bytes = lodgraph::test::meshBytes(m);
  ByteReader r(bytes);
  auto back = deserializeMesh(r);
  EXPECT_TRUE(lodgraph::test::sameConnectivity(back->om(), lodgraph::test::addFaceReference(m.om()))) << what;
  EXPECT_EQ(lodgraph::test::meshBytes(*back), bytes) << what;
  EXPECT_TRUE(back->topologyHashes() == hashesByDefinition(back->om())) << what;
  EXPECT_TRUE(back->topologyHashes() == m.topologyHashes()) << what;
}
}  // namespace

// deserializeMesh builds the connectivity in bulk (TriConnectivityBuilder): the result must be exactly what
// OpenMesh's sequential add_face gives, on meshes whose faces come in an order that exercises add_face's patch
// re-linking (a shuffled grid), with holes, a vertex shared by two fans only (bowtie), a hanging triangle and
// isolated vertices, and on every shared asset (seams split by the reader, non-manifold splits, zero-area faces).
TEST(Data, ConnectivityBuilderEqualsAddFace) {
  {
    const int n = 24;
    Mesh m;
    std::vector<TriMesh::VertexHandle> v;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) v.push_back(m.editOm().add_vertex({double(i), double(j), 0.1 * ((i * j) % 5)}));
    std::vector<std::array<int, 3>> tris = lodgraph::test::gridTrianglesWithHoles(n, 6, 15, 5, 18, 4);
    const int base = int(v.size());
    for (int k = 0; k < 6; ++k) v.push_back(m.editOm().add_vertex({-1.0 - k, -1.0 - 0.5 * k, 0.0}));
    tris.push_back({0, base + 0, base + 1});         // bowtie: a second fan at grid corner 0
    tris.push_back({n, base + 2, base + 3});         // and at corner n
    tris.push_back({base + 1, base + 0, base + 4});  // grows the first bowtie fan
    std::mt19937 rng(2026);
    std::shuffle(tris.begin(), tris.end(), rng);
    size_t added = 0;
    for (auto& t : tris) added += m.addTriangle(v[t[0]], v[t[1]], v[t[2]]).is_valid();
    ASSERT_GT(added, tris.size() - 4);  // add_face may refuse a face or two of this order (complex vertex)
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto h : m.om().halfedges()) m.editOm().set_texcoord2D(h, {u(rng), u(rng)});
    expectCacheRoundTripEqualsAddFace(m, "shuffled grid");
  }
  const char* assets[] = {"oak_medium/oak_medium.obj", "bush_1/bush_1.obj",  "trellis/trellis.obj",
                          "spot/spot_triangulated.obj", "stanford_bunny/stanford-bunny.obj", "spider/spider.obj"};
  const std::string dir = lodgraph::test::sharedDir() + "/assets";
  if (!std::filesystem::is_directory(dir)) GTEST_SKIP() << "missing folder " << dir << " (../shared/assets)";
  for (const char* a : assets) {
    Interrupter intr;
    const Mesh m = readMeshFile(dir + "/" + a, io::BuildOptions{}, intr).mesh;
    ASSERT_GT(m.faceCount(), 100u) << a;
    expectCacheRoundTripEqualsAddFace(m, a);
  }
}

// The canonical-connectivity flag (Mesh::connectivityIsCanonical) is a claim the producers make and every edit
// drops: set by ReadMesh and deserializeMesh, whose meshes are what add_face's sequence over their faces gives
// (checked here against OpenMesh itself); shared with the topology by a copy; kept by unshareTopology (a copy,
// no edit); cleared by editOm, even an edit of UVs only (the flag does not know what changed); never set by a
// plain build through the TriMesh API.
TEST(Data, CanonicalConnectivityFlag) {
  LODGRAPH_REQUIRE_SHARED("assets/spider");
  Interrupter intr;
  const Mesh read = readMeshFile(lodgraph::test::assetPath("spider/spider.obj"), io::BuildOptions{}, intr).mesh;
  EXPECT_TRUE(read.connectivityIsCanonical());
  EXPECT_TRUE(lodgraph::test::sameConnectivity(read.om(), lodgraph::test::addFaceReference(read.om())));
  const std::string bytes = lodgraph::test::meshBytes(read);
  ByteReader r(bytes);
  const auto loaded = deserializeMesh(r);
  EXPECT_TRUE(loaded->connectivityIsCanonical());
  EXPECT_TRUE(lodgraph::test::sameConnectivity(loaded->om(), read.om()));  // the round trip: the very records
  Mesh copy(read);
  EXPECT_TRUE(copy.sharesTopologyWith(read) && copy.connectivityIsCanonical());
  copy.unshareTopology();
  EXPECT_FALSE(copy.sharesTopologyWith(read));
  EXPECT_TRUE(copy.connectivityIsCanonical());
  copy.editOm().set_texcoord2D(TriMesh::HalfedgeHandle(0), {0.5f, 0.5f});
  EXPECT_FALSE(copy.connectivityIsCanonical());
  EXPECT_TRUE(read.connectivityIsCanonical());  // the shared original is not affected
  Mesh api;
  auto v0 = api.editOm().add_vertex({0, 0, 0}), v1 = api.editOm().add_vertex({1, 0, 0}), v2 = api.editOm().add_vertex({0, 1, 0});
  api.editOm().add_face(v0, v1, v2);
  EXPECT_FALSE(api.connectivityIsCanonical());
}

// markConnected marks exactly the vertex-connected components of the seeds (oracle: union-find over the face
// corners) on an asset with many components (the bush's leaves), non-manifold vertices split by the reader and
// isolated vertices; refuses past its limit.
TEST(Data, MarkConnectedMarksComponents) {
  LODGRAPH_REQUIRE_SHARED("assets/bush_1");
  Interrupter intr;
  const Mesh m = readMeshFile(lodgraph::test::assetPath("bush_1/bush_1.obj"), io::BuildOptions{}, intr).mesh;
  const TriMesh& om = m.om();
  const size_t nv = om.n_vertices();
  const std::vector<int> comp = lodgraph::test::vertexComponents(om);
  auto find = [&](int v) { return comp[size_t(v)]; };
  std::mt19937 rng(11);
  for (int trial = 0; trial < 4; ++trial) {
    std::vector<uint8_t> mark(nv, 0), want(nv, 0);
    std::uniform_int_distribution<size_t> pick(0, nv - 1);
    for (int k = 0; k < 3 + 20 * trial; ++k) mark[pick(rng)] = 1;
    for (size_t v = 0; v < nv; ++v)
      if (mark[v]) want[size_t(find(int(v)))] = 1;
    size_t n = 0;
    for (size_t v = 0; v < nv; ++v) n += (want[v] = want[size_t(find(int(v)))]);
    std::vector<uint8_t> limited = mark;
    ASSERT_TRUE(TriConnectivityBuilder::markConnected(om, mark.data(), nv));
    EXPECT_TRUE(mark == want) << "trial " << trial;
    EXPECT_LT(n, nv / 2);  // a few components, not the whole bush
    EXPECT_FALSE(TriConnectivityBuilder::markConnected(om, limited.data(), n - 1));
  }
}

// The builder refuses exactly what add_face refuses (with the preconditions deserializeMesh always checked first:
// distinct vertices, each isolated or on the boundary, no directed edge already used), and what it accepts
// gives the same connectivity: random face sequences on a few vertices hit every refusal and re-linking path.
TEST(Data, ConnectivityBuilderRefusesWhatAddFaceRefuses) {
  omerr().disable();  // add_face reports each refused face on stderr
  std::mt19937 rng(7);
  size_t refused = 0, accepted = 0;
  std::vector<std::pair<int32_t, int>> heTo;  // (halfedge returned by addFace, the vertex it must point to)
  for (int trial = 0; trial < 400; ++trial) {
    const int nv = 4 + trial % 6;
    TriMesh ref;
    for (int i = 0; i < nv; ++i) ref.add_vertex({double(i), double(i * i % 7), 0.0});
    TriConnectivityBuilder b(size_t(nv), 16);
    std::uniform_int_distribution<int> pick(0, nv - 1);
    for (int k = 0; k < 3 * nv; ++k) {
      const int c[3] = {pick(rng), pick(rng), pick(rng)};
      bool addable = c[0] != c[1] && c[1] != c[2] && c[0] != c[2];
      const TriMesh::VertexHandle fv[3] = {ref.vertex_handle(c[0]), ref.vertex_handle(c[1]), ref.vertex_handle(c[2])};
      for (int i = 0; i < 3 && addable; ++i) {
        if (!ref.is_isolated(fv[i]) && !ref.is_boundary(fv[i])) addable = false;
        auto he = ref.find_halfedge(fv[i], fv[(i + 1) % 3]);
        if (he.is_valid() && !ref.is_boundary(he)) addable = false;
      }
      const bool want = addable && ref.add_face(fv[0], fv[1], fv[2]).is_valid();
      int32_t he[3] = {-1, -1, -1};
      ASSERT_EQ(b.addFace(c[0], c[1], c[2], he), want) << "trial " << trial << " face " << k;
      (want ? accepted : refused) += 1;
      if (!want) continue;
      // The face's halfedges as returned: he[0] is its halfedge (pointing to c1), then next: to c2, to c0.
      const size_t fi = b.faceCount() - 1;
      ASSERT_EQ(he[0], b.faceHalfedge(fi));
      ASSERT_EQ(he[1], b.nextHalfedge(he[0]));
      ASSERT_EQ(he[2], b.nextHalfedge(he[1]));
      ASSERT_EQ(b.nextHalfedge(he[2]), he[0]);
      ASSERT_LT(size_t(std::max({he[0], he[1], he[2]})), b.halfedgeCount());
      heTo.push_back({he[0], c[1]}), heTo.push_back({he[1], c[2]}), heTo.push_back({he[2], c[0]});
    }
    TriMesh got;
    for (int i = 0; i < nv; ++i) got.add_vertex(ref.point(ref.vertex_handle(i)));
    b.writeTo(got);
    for (const auto& [h, v] : heTo)  // each returned halfedge points to the corner it was returned for
      ASSERT_EQ(got.to_vertex_handle(TriMesh::HalfedgeHandle(h)).idx(), v) << "trial " << trial;
    heTo.clear();
    // Face halfedges: the builder's points to the face's second vertex; set the reference's the same way.
    for (auto f : ref.faces()) {
      auto h = ref.halfedge_handle(f);
      const auto want = got.halfedge_handle(f);
      for (int k = 0; k < 3 && h != want; ++k) h = ref.next_halfedge_handle(h);
      ASSERT_EQ(h, want) << "trial " << trial << ": face halfedge not in the face";
      ref.set_halfedge_handle(f, h);
    }
    for (auto h : ref.halfedges()) ref.set_texcoord2D(h, {0.f, 0.f}), got.set_texcoord2D(h, {0.f, 0.f});  // no UVs here
    ASSERT_TRUE(lodgraph::test::sameConnectivity(got, ref)) << "trial " << trial;
  }
  omerr().enable();
  EXPECT_GT(accepted, 1000u);
  EXPECT_GT(refused, 1000u);
  // Out-of-range and repeated ids: refused, nothing changed.
  TriConnectivityBuilder b(3, 1);
  EXPECT_FALSE(b.addFace(0, 1, 3));
  EXPECT_FALSE(b.addFace(-1, 1, 2));
  EXPECT_FALSE(b.addFace(0, 0, 2));
  EXPECT_EQ(b.faceCount(), 0u);
  EXPECT_TRUE(b.addFace(0, 1, 2));
  EXPECT_FALSE(b.addFace(0, 1, 2));  // the same directed edges again
  EXPECT_EQ(b.faceCount(), 1u);
}

// A stream whose face list is not a valid OpenMesh mesh is one "corrupt mesh" error naming the face.
TEST(Data, MeshStreamWithNonManifoldFaceIsCorrupt) {
  Mesh m = smallMesh();
  std::string bytes = lodgraph::test::meshBytes(m);
  // Face 2's corners := face 0's (the same directed edges twice). The faces are last, 97 bytes each (see
  // MeshBytesFollowTheFieldByFieldLayout).
  const size_t faceRec = 3 * (4 + 8) + 12 + 12 + 24 + 4 + 4 + 1 + 4;
  const size_t facesAt = bytes.size() - 3 * faceRec;
  for (int k = 0; k < 3; ++k)
    std::memcpy(&bytes[facesAt + 2 * faceRec + 12 * k], &bytes[facesAt + 12 * k], 4);
  ByteReader r(bytes);
  try {
    deserializeMesh(r);
    FAIL() << "accepted a face that repeats face 0";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt mesh: face 2 is not manifold"), std::string::npos) << e.what();
  }
}

// firstNonFiniteVertex (the stages' shared refusal of NaN / inf positions) against a plain std::isfinite scan, on
// random positions with bad coordinates at random places, finite extremes (DBL_MAX, subnormals, -0) and no
// vertices; and the stages that use it (classification, voxelization, rendering) name the vertex it finds.
TEST(Data, FirstNonFiniteVertexEqualsScan) {
  using L = std::numeric_limits<double>;
  const double specials[] = {L::quiet_NaN(), -L::quiet_NaN(), L::infinity(), -L::infinity(), L::max(), -L::max(),
                             L::denorm_min(), -L::denorm_min(), L::min(), -0.0, 0.0};
  std::mt19937 rng(7);
  auto scan = [](const TriMesh& om) -> int64_t {
    for (size_t v = 0; v < om.n_vertices(); ++v)
      for (int k = 0; k < 3; ++k)
        if (!std::isfinite(om.point(TriMesh::VertexHandle(int(v)))[k])) return int64_t(v);
    return -1;
  };
  EXPECT_EQ(firstNonFiniteVertex(TriMesh()), -1);
  int bad = 0;
  for (int trial = 0; trial < 300; ++trial) {
    TriMesh om;
    const int nv = 1 + int(rng() % 200);
    std::uniform_real_distribution<double> u(-1e3, 1e3);
    for (int v = 0; v < nv; ++v) om.add_vertex(TriMesh::Point(u(rng), u(rng), u(rng)));
    for (int j = 0, n = int(rng() % 4); j < n; ++j) {
      TriMesh::Point& p = om.point(TriMesh::VertexHandle(int(rng() % nv)));
      p[rng() % 3] = specials[rng() % std::size(specials)];
    }
    const int64_t expect = scan(om);
    bad += expect >= 0;
    ASSERT_EQ(firstNonFiniteVertex(om), expect) << "trial " << trial;
  }
  EXPECT_GT(bad, 50);  // both outcomes were exercised
  EXPECT_LT(bad, 250);

  // The stages: a 2x1 quad strip with vertex 4's z made NaN.
  Mesh m;
  TriMesh& om = m.editOm();
  TriMesh::VertexHandle v[6];
  for (int i = 0; i < 6; ++i) v[i] = om.add_vertex(TriMesh::Point(i % 3, i / 3, 0));
  m.addTriangle(v[0], v[1], v[4]), m.addTriangle(v[0], v[4], v[3]);
  m.addTriangle(v[1], v[2], v[5]), m.addTriangle(v[1], v[5], v[4]);
  m.editOm().point(v[4])[2] = L::quiet_NaN();
  auto expectNamed = [](auto&& stage, const char* what) {
    try {
      stage();
      ADD_FAILURE() << what << " accepted a NaN vertex";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("vertex 4 has a non-finite"), std::string::npos) << what << ": " << e.what();
    }
  };
  expectNamed([&] { classify::buildMacroTopology(m); }, "classification");
  expectNamed([&] { buildVoxelSoup(m, VoxelFaceSelection::All, nullptr, nullptr); }, "voxelization");
  expectNamed(
      [&] {
        Interrupter intr;
        render::RenderOptions ro;
        ro.alpha = render::AlphaSource::Faces, ro.spp = 1;
        render::renderScene(&m, nullptr, render::makeCameras({0, 0, 0}, {2, 1, 1}, render::CameraOptions{}), ro, intr);
      },
      "rendering");
}

namespace {
// The VmFlags line of the /proc/self/smaps mapping that contains address a ("" if none).
std::string vmFlagsAt(const void* a) {
  std::ifstream in("/proc/self/smaps");
  std::string line;
  bool inside = false;
  const uintptr_t x = reinterpret_cast<uintptr_t>(a);
  while (std::getline(in, line)) {
    uintptr_t lo = 0, hi = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx ", &lo, &hi) == 2 && line.find('-') < line.find(' ')) {
      inside = x >= lo && x < hi;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) return line;
  }
  return "";
}
bool hasHugeAdvice(const void* a) { return vmFlagsAt(a).find(" hg") != std::string::npos; }
}  // namespace

// adviseHugePages / LargeArrayAllocator (lodgraph/memory.hpp): the whole 2 MiB pages inside the range are advised
// for transparent huge pages (the kernel flags them "hg" in smaps), nothing around them; allocations of 2 MiB or more
// start on a 2 MiB boundary and are advised; the attribute columns and their copies use the allocator.
TEST(Data, LargeArraysAreHugePageAdvised) {
  EXPECT_FALSE(adviseHugePages(nullptr, 8 * kHugePageBytes));
  {
    LargeBuffer<uint8_t> small(kHugePageBytes - 1);  // below the threshold: plain operator new, no advice
    EXPECT_FALSE(adviseHugePages(small.data(), small.size()));
  }
#if defined(__linux__)
  if (!std::filesystem::exists("/sys/kernel/mm/transparent_hugepage")) {
    // A kernel without THP: the advice is refused (madvise EINVAL), reported as not given; memory stays usable.
    LargeBuffer<uint8_t> buf(2 * kHugePageBytes);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(buf.data()) % kHugePageBytes, 0u);
    EXPECT_FALSE(adviseHugePages(buf.data(), buf.size()));
    std::memset(buf.data(), 1, buf.size());
    return;
  }
#else
  LargeBuffer<uint8_t> other(2 * kHugePageBytes);  // elsewhere: aligned, never advised
  EXPECT_EQ(reinterpret_cast<uintptr_t>(other.data()) % kHugePageBytes, 0u);
  EXPECT_FALSE(adviseHugePages(other.data(), other.size()));
  return;
#endif
  // On a fresh mapping (no earlier advice on it, unlike a block the allocator recycles), offsets in MiB from a 2 MiB
  // boundary `base`: [1, 3.5) holds no whole 2 MiB page; [1, 10) holds the four of [2, 10), advised, nothing else.
  const size_t M = kHugePageBytes / 2, span = 12 * M;
  void* map = mmap(nullptr, span + kHugePageBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(map, MAP_FAILED);
  char* base = reinterpret_cast<char*>((reinterpret_cast<uintptr_t>(map) + kHugePageBytes - 1) & ~uintptr_t(kHugePageBytes - 1));
  EXPECT_FALSE(adviseHugePages(base + M, 2 * M + M / 2));  // [1, 3.5) MiB: no whole page
  EXPECT_FALSE(hasHugeAdvice(base + 2 * M));
  EXPECT_TRUE(adviseHugePages(base + M, 9 * M));
  EXPECT_FALSE(hasHugeAdvice(base + 2 * M - 1)) << vmFlagsAt(base + 2 * M - 1);
  EXPECT_TRUE(hasHugeAdvice(base + 2 * M)) << vmFlagsAt(base + 2 * M);
  EXPECT_TRUE(hasHugeAdvice(base + 10 * M - 1));
  EXPECT_FALSE(hasHugeAdvice(base + 10 * M)) << vmFlagsAt(base + 10 * M);
  munmap(map, span + kHugePageBytes);

  // 3.5 MiB from the allocator: aligned, its first page advised, writable end to end.
  const size_t n = 7 * M;
  LargeBuffer<uint8_t> buf(n);
  ASSERT_EQ(reinterpret_cast<uintptr_t>(buf.data()) % kHugePageBytes, 0u);
  EXPECT_TRUE(hasHugeAdvice(buf.data())) << vmFlagsAt(buf.data());
  EXPECT_TRUE(hasHugeAdvice(buf.data() + kHugePageBytes - 1));
  std::memset(buf.data(), 1, n);
  EXPECT_EQ(buf.data()[n - 1], 1);

  // A column of 2 MiB or more: aligned and advised; its copies too (same allocator).
  Mesh m;
  m.sggx.values().resize(kHugePageBytes / sizeof(Sggx) + 1);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(m.sggx.data()) % kHugePageBytes, 0u);
  EXPECT_TRUE(hasHugeAdvice(m.sggx.data()));
  const Mesh copy = m;
  EXPECT_EQ(reinterpret_cast<uintptr_t>(copy.sggx.data()) % kHugePageBytes, 0u);
  EXPECT_TRUE(hasHugeAdvice(copy.sggx.data()));
  EXPECT_TRUE(copy.sggx == m.sggx);
}
