// ReadMesh readers: OBJ/MTL parsing, welding, degenerate/non-manifold policy, glTF, shared assets.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <algorithm>
#include <limits>
#include <map>
#include <random>

#include "io/ReadMesh.hpp"
#include "io/gltf_reader.hpp"
#include "io/obj_reader.hpp"
#include "test_support.hpp"

using namespace lodgraph;
namespace fs = std::filesystem;

namespace {
void writeFile(const std::string& p, const std::string& s) {
  std::ofstream o(p, std::ios::binary);
  o << s;
}
double soupArea(const io::MeshSoup& s) {
  double a = 0;
  for (size_t t = 0; t < s.trianglesRead(); ++t) {
    const auto& p0 = s.positions[s.corners[3 * t].position];
    const auto& p1 = s.positions[s.corners[3 * t + 1].position];
    const auto& p2 = s.positions[s.corners[3 * t + 2].position];
    a += 0.5 * OpenMesh::cross(p1 - p0, p2 - p0).norm();
  }
  return a;
}
double meshArea(const Mesh& m) {
  double a = 0;
  for (auto f : m.om().faces()) a += m.faceArea(f);
  return a;
}
ReadMeshResult readDefault(const std::string& p) {
  Interrupter intr;
  return readMeshFile(p, io::BuildOptions{}, intr);
}
}  // namespace

TEST(ObjReader, FanTriangulationNegativeIndicesAndMaterials) {
  test::TempDir d;
  writeFile(d / "m.mtl",
            "newmtl a\nKd 0.5 0.25 0.125\nNs 98\nd 0.5\nmap_Kd .\\tex\\a.png\n"
            "newmtl b\nKs 0.1\nPr 0.6\nnorm -bm 1 n.png\nmap_d -clamp on alpha file.png\n");
  writeFile(d / "m.obj",
            "mtllib m.mtl\n"
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
            "usemtl b\n"
            "f 1/1 2/2 3/3 5 4/4\n"    // pentagon -> 3 triangles
            "usemtl a\n"
            "f -5 -4 -1\n");           // negative indices: 1 2 5
  Interrupter intr;
  io::MeshSoup s = io::readObj(d / "m.obj", intr);
  EXPECT_EQ(s.facesRead, 2u);
  ASSERT_EQ(s.trianglesRead(), 4u);
  EXPECT_EQ(s.corners[9].position, 0);
  EXPECT_EQ(s.corners[10].position, 1);
  EXPECT_EQ(s.corners[11].position, 4);
  // Fan: (0,1,2), (0,2,4), (0,4,3)
  EXPECT_EQ(s.corners[3].position, 0);
  EXPECT_EQ(s.corners[4].position, 2);
  EXPECT_EQ(s.corners[5].position, 4);
  EXPECT_EQ(s.corners[5].uv, -1);
  EXPECT_EQ(s.corners[8].uv, 3);
  ASSERT_EQ(s.materials.size(), 2u);  // used materials, first-use order
  EXPECT_EQ(s.materials[0].name, "b");
  EXPECT_EQ(s.triMaterial[0], 0);
  EXPECT_EQ(s.triMaterial[3], 1);
  const Material& a = s.materials[1];
  EXPECT_FLOAT_EQ(a.diffuse[1], 0.25f);
  EXPECT_NEAR(a.roughness, std::sqrt(2.0 / 100.0), 1e-6);  // Ns 98 → α = sqrt(2/(Ns+2))
  EXPECT_FLOAT_EQ(a.opacity, 0.5f);
  EXPECT_EQ(a.diffuseMap.path, (fs::absolute(d.path) / "tex" / "a.png").lexically_normal().string());
  const Material& b = s.materials[0];
  EXPECT_NEAR(b.roughness, 0.36, 1e-6);  // Pr 0.6 → α = 0.36
  EXPECT_FLOAT_EQ(b.specular[2], 0.1f);
  EXPECT_EQ(fs::path(b.normalMap.path).filename(), "n.png");
  EXPECT_EQ(fs::path(b.alphaMap.path).filename(), "alpha file.png");  // spaces kept, options skipped
  EXPECT_EQ(b.location, "m.mtl:6");
  EXPECT_FALSE(s.warnings.empty());  // -clamp on is reported
}

TEST(ObjReader, ErrorsCarryFileAndLine) {
  test::TempDir d;
  writeFile(d / "bad.obj", "v 0 0 0\nv 1 0 0\n\nf 1 2 7\n");
  Interrupter intr;
  try {
    io::readObj(d / "bad.obj", intr);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), (d / "bad.obj") + ":4") << e.located();
    EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos);
  }
  writeFile(d / "bad2.obj", "v 0 0\n");
  try {
    io::readObj(d / "bad2.obj", intr);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), (d / "bad2.obj") + ":1");
  }
  writeFile(d / "bad3.obj", "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  try {
    io::readObj(d / "bad3.obj", intr);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), (d / "bad3.obj") + ":1");
  }
  writeFile(d / "bad.mtl", "newmtl x\nKd 0.5 abc 1\n");
  std::vector<Material> mats;
  std::vector<std::string> w;
  try {
    io::readMtl(d / "bad.mtl", mats, w);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), (d / "bad.mtl") + ":2");
  }
}

TEST(BuildMesh, WeldsSeamsKeepsCornerUvsDropsDegenerateSplitsNonManifold) {
  io::MeshSoup s;
  // Two triangles sharing edge (1,2) but with duplicated positions (a UV seam).
  s.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                 // a third and fourth triangle on the same edge (fin): non-manifold edge
                 {1, 0, 0}, {0, 1, 0}, {0.5, 0.5, 1}, {0, 1, 0}, {1, 0, 0}, {0.5, 0.5, -1},
                 // degenerate: coincident after welding
                 {2, 2, 2}, {2, 2, 2.0000000001}, {3, 2, 2}};
  s.uvs = {{0, 0}, {1, 0}, {0, 1}, {0.5f, 0.5f}, {0.25f, 0.75f}, {0.125f, 0.375f}};
  s.corners = {{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}, {6, -1}, {7, -1}, {8, -1},
               {9, -1}, {10, -1}, {11, -1}, {12, -1}, {13, -1}, {14, -1}};
  s.facesRead = 5;
  // Orientation: tri0 (0,1,2) has edge 1->2; tri1 (1',4,2') has 2'... (1,1,0)->(0,1,0)->(1,0,0).
  io::BuildOptions opt;
  opt.weldTolerance = 1e-6;
  io::BuildStats st;
  Interrupter intr;
  Mesh m = io::buildMesh(s, opt, st, intr);
  EXPECT_EQ(st.trianglesRead, 5u);
  EXPECT_EQ(st.droppedDegenerate, 1u);
  EXPECT_EQ(st.facesOut, 4u);
  EXPECT_EQ(m.faceCount(), 4u);
  EXPECT_GE(st.splitNonManifold, 1u);
  EXPECT_EQ(st.facesOut + st.droppedDegenerate, st.trianglesRead);
  EXPECT_EQ(m.vertexCount(), 6u + 3 * st.splitNonManifold);
  // Area conserved (the dropped face has zero area up to 1e-10).
  EXPECT_NEAR(meshArea(m), soupArea(s), 1e-9);
  // Seam: faces 0 and 1 share a vertex handle for position (1,0,0) yet keep their own UVs.
  auto f0 = m.om().face_handle(0), f1 = m.om().face_handle(1);
  std::map<int, OpenMesh::Vec2f> uv0, uv1;
  for (auto h : m.om().fh_range(f0)) uv0[m.om().to_vertex_handle(h).idx()] = m.om().texcoord2D(h);
  for (auto h : m.om().fh_range(f1)) uv1[m.om().to_vertex_handle(h).idx()] = m.om().texcoord2D(h);
  int shared = 0;
  for (auto& [v, uv] : uv0)
    if (uv1.count(v)) {
      ++shared;
      EXPECT_NE(uv, uv1[v]);
    }
  EXPECT_EQ(shared, 2);
  EXPECT_EQ(uv0[1], OpenMesh::Vec2f(1, 0));
  EXPECT_EQ(uv1[1], OpenMesh::Vec2f(0.5f, 0.5f));
  // Exact welding only (tolerance 0) keeps the near-duplicate apart: the face is then not degenerate.
  opt.weldTolerance = 0;
  io::BuildStats st0;
  Mesh m0 = io::buildMesh(s, opt, st0, intr);
  EXPECT_EQ(st0.droppedDegenerate, 0u);
  EXPECT_EQ(m0.faceCount(), 5u);
}

// weldPositions against the definition, by brute force: position i's representative is the lowest-index earlier
// representative within tol (|p_r - p_i|^2 <= tol^2), else i itself. Clusters straddling cells, pairs at about
// tol, a dense patch (many representatives per cell), a far-from-origin copy (coarse ulp), non-finite values.
TEST(BuildMesh, WeldPositionsEqualsBruteForceDefinition) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  const double tol = 1e-3;
  std::vector<OpenMesh::Vec3d> p;
  for (int c = 0; c < 400; ++c) {  // clusters: a centre and a few points at 0.3..1.6 tol from it or each other
    OpenMesh::Vec3d q(u(rng), u(rng), u(rng));
    p.push_back(q);
    for (int k = int(u(rng) * 5); k > 0; --k) {
      OpenMesh::Vec3d d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
      q += d.normalized() * (tol * (0.3 + 1.3 * u(rng)));
      p.push_back(q);
    }
  }
  for (int i = 0; i < 40; ++i)  // exactly tol apart along an axis (boundary of the test)
    p.push_back(OpenMesh::Vec3d(0.25 + i * tol, 0.5, 0.5));
  for (int i = 0; i < 12; ++i)  // dense patch: spacing tol / 2, 12^3 points in a few cells
    for (int j = 0; j < 12; ++j)
      for (int k = 0; k < 12; ++k) p.push_back(OpenMesh::Vec3d(0.7 + i * tol * 0.5, 0.1 + j * tol * 0.5, 0.3 + k * tol * 0.5));
  std::shuffle(p.begin(), p.end(), rng);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  p.insert(p.begin(), OpenMesh::Vec3d(nan, 0, 0));  // a non-finite first position (the grid origin skips it)
  p.push_back({nan, 0, 0}), p.push_back({inf, 1, 1}), p.push_back({inf, 1, 1}), p.push_back({-inf, 0, 0});
  auto brute = [&](const std::vector<OpenMesh::Vec3d>& q, double t) {
    std::vector<int32_t> rep(q.size());
    std::vector<int32_t> reps;
    for (size_t i = 0; i < q.size(); ++i) {
      int32_t best = -1;
      for (int32_t r : reps)
        if ((q[size_t(r)] - q[i]).sqrnorm() <= t * t && (best < 0 || r < best)) best = r;
      rep[i] = best >= 0 ? best : int32_t(i);
      if (best < 0) reps.push_back(int32_t(i));
    }
    return rep;
  };
  for (double offset : {0.0, -3.0, 1e9}) {
    std::vector<OpenMesh::Vec3d> q = p;
    for (auto& x : q) x += OpenMesh::Vec3d(offset, -offset, offset);
    size_t unique = 0;
    const std::vector<int32_t> got = io::weldPositions(q, tol, &unique);
    const std::vector<int32_t> want = brute(q, tol);
    ASSERT_EQ(got, want) << "offset " << offset;
    size_t wantUnique = 0;
    for (size_t i = 0; i < want.size(); ++i) wantUnique += want[i] == int32_t(i);
    EXPECT_EQ(unique, wantUnique);
    if (offset == 0.0) EXPECT_LT(wantUnique, q.size() - 500) << "the case welds many positions";
  }
  // Exact welding (tolerance 0): equal positions only, -0 == +0, non-finite ones never.
  std::vector<OpenMesh::Vec3d> q = p;
  for (int i = 0; i < 300; ++i) q.push_back(p[size_t(rng() % p.size())]);
  q.push_back({-0.0, 1, 2}), q.push_back({0.0, 1, 2}), q.push_back({0.0, -0.0, 2});
  std::shuffle(q.begin(), q.end(), rng);
  size_t unique = 0;
  const std::vector<int32_t> want = brute(q, 0.0);
  ASSERT_EQ(io::weldPositions(q, 0.0, &unique), want);
  size_t wantUnique = 0;
  for (size_t i = 0; i < want.size(); ++i) wantUnique += want[i] == int32_t(i);
  EXPECT_EQ(unique, wantUnique);
  EXPECT_LE(wantUnique, q.size() - 300);
}

TEST(GltfReader, NodeTransformsMaterialSplitAndAlpha) {
  test::TempDir d;
  // One triangle, float positions + uvs + u16 indices in an embedded base64 buffer.
  std::string bin;
  auto putf = [&](float f) { bin.append(reinterpret_cast<const char*>(&f), 4); };
  float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  float uv[6] = {0, 0, 1, 0, 0, 1};
  for (float f : pos) putf(f);
  for (float f : uv) putf(f);
  uint16_t idx[3] = {0, 1, 2};
  bin.append(reinterpret_cast<const char*>(idx), 6);
  bin.append(2, '\0');
  static const char* b64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string enc;
  for (size_t i = 0; i < bin.size(); i += 3) {
    uint32_t v = uint8_t(bin[i]) << 16 | (i + 1 < bin.size() ? uint8_t(bin[i + 1]) << 8 : 0) |
                 (i + 2 < bin.size() ? uint8_t(bin[i + 2]) : 0);
    enc += b64[(v >> 18) & 63];
    enc += b64[(v >> 12) & 63];
    enc += i + 1 < bin.size() ? b64[(v >> 6) & 63] : '=';
    enc += i + 2 < bin.size() ? b64[v & 63] : '=';
  }
  writeFile(d / "tex.png", "not really a png");
  std::string json = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
    "nodes":[{"translation":[10,0,0],"children":[1]},{"scale":[2,-1,1],"mesh":0}],
    "meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"indices":2,"material":0}]}],
    "materials":[{"name":"leaf","alphaMode":"MASK","alphaCutoff":0.4,"doubleSided":true,
      "pbrMetallicRoughness":{"baseColorFactor":[0.5,0.5,0.5,0.9],"metallicFactor":0.25,"roughnessFactor":0.6,
      "baseColorTexture":{"index":0}},"normalTexture":{"index":0}}],
    "textures":[{"source":0}],"images":[{"uri":"tex.png"}],
    "buffers":[{"byteLength":)" + std::to_string(bin.size()) + R"(,"uri":"data:application/octet-stream;base64,)" + enc + R"("}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":24},{"buffer":0,"byteOffset":60,"byteLength":6}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
      {"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"},
      {"bufferView":2,"componentType":5123,"count":3,"type":"SCALAR"}]})";
  writeFile(d / "t.gltf", json);
  Interrupter intr;
  io::MeshSoup s = io::readGltf(d / "t.gltf", intr);
  ASSERT_EQ(s.trianglesRead(), 1u);
  // World = T(10,0,0) · S(2,-1,1): (1,0,0) → (12,0,0), (0,1,0) → (10,-1,0); mirrored → winding flipped.
  EXPECT_EQ(s.positions[s.corners[0].position], OpenMesh::Vec3d(10, 0, 0));
  EXPECT_EQ(s.positions[s.corners[1].position], OpenMesh::Vec3d(10, -1, 0));
  EXPECT_EQ(s.positions[s.corners[2].position], OpenMesh::Vec3d(12, 0, 0));
  EXPECT_EQ(s.uvs[s.corners[1].uv], OpenMesh::Vec2f(0, 0));  // v flipped: (0,1) → (0,0)
  ASSERT_EQ(s.materials.size(), 1u);
  const Material& m = s.materials[0];
  EXPECT_NEAR(m.diffuse[0], 0.5 * 0.75, 1e-6);
  EXPECT_NEAR(m.specular[0], 0.04 * 0.75 + 0.25 * 0.5, 1e-6);
  EXPECT_NEAR(m.roughness, 0.36, 1e-6);
  EXPECT_NEAR(m.opacity, 0.9, 1e-6);
  EXPECT_NEAR(m.alphaCutoff, 0.4, 1e-6);
  EXPECT_EQ(m.alphaMap.path, m.diffuseMap.path);
  EXPECT_EQ(m.normalMap.path, fs::absolute(d / "tex.png").lexically_normal().string());
  EXPECT_EQ(m.diffuseMap.colorSpace, "srgb_tx");
  // The flipped triangle still has positive area and survives the build.
  Mesh mesh = readDefault(d / "t.gltf").mesh;
  EXPECT_EQ(mesh.faceCount(), 1u);
  EXPECT_NEAR(meshArea(mesh), 1.0, 1e-12);
}

// Shared assets: counts from each SOURCE.txt.
struct AssetCase {
  const char* folder;
  const char* file;
  size_t triangles;
  std::map<std::string, size_t> perMaterial;  // triangles per used material (as read)
  size_t degenerate;
};

class SharedAssets : public ::testing::TestWithParam<AssetCase> {};

TEST_P(SharedAssets, LoadsWithSourceCounts) {
  const AssetCase& c = GetParam();
  LODGRAPH_REQUIRE_SHARED(std::string("assets/") + c.folder);
  const std::string path = test::assetPath(std::string(c.folder) + "/" + c.file);
  Interrupter intr;
  io::MeshSoup soup = io::readObj(path, intr);
  ASSERT_EQ(soup.trianglesRead(), c.triangles);
  ReadMeshResult r = readDefault(path);
  EXPECT_EQ(r.stats.trianglesRead, c.triangles);
  EXPECT_EQ(r.stats.droppedDegenerate, c.degenerate);
  EXPECT_EQ(r.mesh.faceCount() + r.stats.droppedDegenerate, c.triangles);
  EXPECT_NEAR(meshArea(r.mesh), soupArea(soup), 1e-9 * soupArea(soup));  // no face with area lost
  ASSERT_EQ(r.mesh.materials.size(), c.perMaterial.size());
  std::map<std::string, size_t> counts;
  for (size_t t = 0; t < soup.trianglesRead(); ++t)
    if (soup.triMaterial[t] >= 0) counts[soup.materials[soup.triMaterial[t]].name]++;
  EXPECT_EQ(counts, c.perMaterial);
  for (const auto& m : r.mesh.materials)
    for (const TextureRef* t : {&m.diffuseMap, &m.specularMap, &m.roughnessMap, &m.alphaMap, &m.normalMap})
      if (!t->path.empty()) {
        EXPECT_TRUE(fs::path(t->path).is_absolute()) << t->path;
        EXPECT_TRUE(fs::exists(t->path)) << m.name << ": " << t->path;
      }
  // Welding merges UV-seam duplicates: fewer vertices than read (every asset here has seams or
  // shared positions), and per-face source indices point into the read triangles.
  EXPECT_LE(r.stats.weldedVertices, r.stats.verticesRead);
  for (auto f : r.mesh.om().faces()) {
    int src = r.mesh.source[f];
    ASSERT_GE(src, 0);
    ASSERT_LT(size_t(src), soup.facesRead);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Assets, SharedAssets,
    ::testing::Values(AssetCase{"oak_medium", "oak_medium.obj", 13806, {{"bark", 3166}, {"leaves", 10640}}, 0},
                      AssetCase{"bush_1", "bush_1.obj", 13872, {{"bark", 8880}, {"leaves", 4992}}, 0},
                      AssetCase{"trellis", "trellis.obj", 10776, {{"bark", 7608}, {"leaves", 2688}, {"trellis", 480}}, 0},
                      AssetCase{"spot", "spot_triangulated_textured.obj", 5856, {{"spot", 5856}}, 0},
                      AssetCase{"stanford_bunny", "stanford-bunny.obj", 69451, {}, 0},
                      AssetCase{"spider", "spider.obj", 1368,
                                {{"BeinTex", 952}, {"Skin", 260}, {"HLeibTex", 80}, {"Augentex", 76}}, 56}),
    [](const auto& info) { return std::string(info.param.folder); });

TEST(SharedAssetsDetail, SpiderWindowsPathsAndBunnyWithoutUvs) {
  LODGRAPH_REQUIRE_SHARED("assets/spider");
  LODGRAPH_REQUIRE_SHARED("assets/stanford_bunny");
  ReadMeshResult sp = readDefault(test::assetPath("spider/spider.obj"));
  EXPECT_EQ(sp.materialsDefined, 5u);
  for (const auto& m : sp.mesh.materials) {
    EXPECT_EQ(m.diffuseMap.path.find('\\'), std::string::npos);
    EXPECT_EQ(fs::path(m.diffuseMap.path).parent_path(), fs::path(test::assetPath("spider")).lexically_normal());
  }
  ReadMeshResult bn = readDefault(test::assetPath("stanford_bunny/stanford-bunny.obj"));
  EXPECT_EQ(bn.mesh.faceCount(), 69451u);
  EXPECT_TRUE(bn.mesh.materials.empty());
  for (auto f : bn.mesh.om().faces()) ASSERT_EQ(bn.mesh.material[f], -1);
  EXPECT_EQ(bn.stats.weldedVertices, 35947u);
}

// A binary glTF (.glb): header + JSON chunk + BIN chunk, written byte by byte here.
TEST(GltfReader, BinaryGlbContainer) {
  test::TempDir d;
  std::string bin;
  auto putf = [&](float f) { bin.append(reinterpret_cast<const char*>(&f), 4); };
  for (float f : {0.f, 0.f, 0.f, 2.f, 0.f, 0.f, 0.f, 3.f, 0.f}) putf(f);
  uint16_t idx[3] = {0, 1, 2};
  bin.append(reinterpret_cast<const char*>(idx), 6);
  while (bin.size() % 4) bin.push_back('\0');
  std::string json = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
    "nodes":[{"translation":[0,0,5],"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
    "buffers":[{"byteLength":)" + std::to_string(bin.size()) + R"(}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[2,3,0]},
      {"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]})";
  while (json.size() % 4) json.push_back(' ');
  std::string glb;
  auto put32 = [&](uint32_t v) { glb.append(reinterpret_cast<const char*>(&v), 4); };
  glb += "glTF";
  put32(2);
  put32(uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  put32(uint32_t(json.size()));
  glb += "JSON";
  glb += json;
  put32(uint32_t(bin.size()));
  glb.append("BIN\0", 4);
  glb += bin;
  writeFile(d / "t.glb", glb);
  Interrupter intr;
  io::MeshSoup s = io::readGltf(d / "t.glb", intr);
  ASSERT_EQ(s.trianglesRead(), 1u);
  EXPECT_EQ(s.positions[s.corners[0].position], OpenMesh::Vec3d(0, 0, 5));
  Mesh mesh = readDefault(d / "t.glb").mesh;
  EXPECT_EQ(mesh.faceCount(), 1u);
  EXPECT_NEAR(meshArea(mesh), 3.0, 1e-12);
  // A truncated .glb is a clear input error naming the file.
  writeFile(d / "cut.glb", glb.substr(0, glb.size() - 10));
  try {
    io::readGltf(d / "cut.glb", intr);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.where() + e.what()).find("cut.glb"), std::string::npos) << e.where() << " " << e.what();
  }
}
