// PLY writer/reader round trips (lodgraph → lodgraph, lodgraph → OpenMesh) and the preview renderer.
#include <cstring>
#include <filesystem>
#include <fstream>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <OpenMesh/Core/IO/MeshIO.hh>

#include "common/ply.hpp"
#include "common/preview.hpp"
#include "io/ReadMesh.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using OpenMesh::Vec3d;

namespace {
Mesh attributedMesh() {
  Interrupter intr;
  Mesh m = readMeshFile(test::assetPath("spot/spot_triangulated_textured.obj"), {}, intr).mesh;
  for (auto f : m.om().faces()) {
    const int i = f.idx();
    m.albedo[f] = {i * 1e-4f, 0.5f, 1.f / (i + 1)};
    m.specular[f] = {0.04f, i * 3e-5f, 0.f};
    m.sggx[f] = {0.1f + i * 1e-5f, 0.2f, 0.7f, -0.01f, 0.02f * (i % 3), 0.003f};
    m.coverage[f] = float(i % 11) / 10.f;
  }
  return m;
}
}  // namespace

TEST(Ply, RoundTripThroughLodgraphReader) {
  LODGRAPH_REQUIRE_SHARED("assets/spot");
  Mesh m = attributedMesh();
  const std::string bytes = writePlyBytes(m);
  Mesh r = readPlyMesh(bytes, "mem.ply");
  ASSERT_EQ(r.vertexCount(), m.vertexCount());
  ASSERT_EQ(r.faceCount(), m.faceCount());
  for (auto v : m.om().vertices())
    for (int c = 0; c < 3; ++c) ASSERT_EQ(float(r.om().point(v)[c]), float(m.om().point(v)[c]));
  for (auto f : m.om().faces()) {
    ASSERT_EQ(r.albedo[f], m.albedo[f]);
    ASSERT_EQ(r.specular[f], m.specular[f]);
    ASSERT_EQ(r.sggx[f], m.sggx[f]);
    ASSERT_EQ(r.coverage[f], m.coverage[f]);
    std::vector<int> a, b;
    for (auto v : m.om().fv_range(f)) a.push_back(v.idx());
    for (auto v : r.om().fv_range(f)) b.push_back(v.idx());
    ASSERT_EQ(a, b);
  }
  // Deterministic bytes; debug colours add three uchar properties per face.
  EXPECT_EQ(writePlyBytes(r), bytes);
  PlyOptions o;
  o.faceColors.assign(m.faceCount(), {0, 255, 0});
  const std::string coloured = writePlyBytes(m, o);
  EXPECT_EQ(coloured.size() - bytes.size(), 3 * m.faceCount() + std::string("property uchar red\nproperty uchar green\nproperty uchar blue\n").size());
  o.faceColors.pop_back();
  EXPECT_THROW(writePlyBytes(m, o), ComputeError);
  // Truncated data is an input error, not a crash.
  EXPECT_THROW(readPlyMesh(bytes.substr(0, bytes.size() - 7), "cut.ply"), InputError);
}

TEST(Ply, OpenMeshReadsOurFile) {
  LODGRAPH_REQUIRE_SHARED("assets/spot");
  Mesh m = attributedMesh();
  test::TempDir d;
  PlyOptions o;
  o.faceColors.resize(m.faceCount());
  for (auto f : m.om().faces()) o.faceColors[f.idx()] = {uint8_t(f.idx() % 256), 7, 200};
  {
    std::ofstream out(d / "m.ply", std::ios::binary);
    out << writePlyBytes(m, o);
  }
  OpenMesh::TriMesh_ArrayKernelT<> om;
  om.request_face_colors();
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::FaceColor | OpenMesh::IO::Options::Binary;
  ASSERT_TRUE(OpenMesh::IO::read_mesh(om, d / "m.ply", opt));
  ASSERT_EQ(om.n_vertices(), m.vertexCount());
  ASSERT_EQ(om.n_faces(), m.faceCount());
  for (auto v : om.vertices())
    for (int c = 0; c < 3; ++c) ASSERT_EQ(om.point(v)[c], float(m.om().point(TriMesh::VertexHandle(v.idx()))[c]));
  ASSERT_TRUE(opt.face_has_color());
  for (auto f : om.faces()) {
    auto col = om.color(f);
    ASSERT_EQ(int(col[0]), f.idx() % 256);
    ASSERT_EQ(int(col[2]), 200);
  }
}

TEST(Ply, AsciiAndPolygonsReadThroughReadMesh) {
  test::TempDir d;
  {
    std::ofstream out(d / "a.ply");
    out << "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0\n1 0 0\n1 1 0\n0.5 1.5 0\n0 1 0\n5 0 1 2 3 4\n";
  }
  Interrupter intr;
  ReadMeshResult r = readMeshFile(d / "a.ply", {}, intr);
  EXPECT_EQ(r.stats.facesRead, 1u);
  EXPECT_EQ(r.mesh.faceCount(), 3u);
  double area = 0;
  for (auto f : r.mesh.om().faces()) area += r.mesh.faceArea(f);
  EXPECT_NEAR(area, 1.25, 1e-12);
  {
    std::ofstream out(d / "b.ply");
    out << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty blah y\nend_header\n";
  }
  try {
    readMeshFile(d / "b.ply", {}, intr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), (d / "b.ply") + ":5");
  }
}

TEST(Preview, DeterministicZBufferedRasterAndPng) {
  Mesh m;
  // A red square at z = 0 in front of (view along −z) a green one at z = −1 that is larger.
  auto add = [&](double z, double s) {
    TriMesh::VertexHandle v[4] = {m.editOm().add_vertex(Vec3d(-s, -s, z)), m.editOm().add_vertex(Vec3d(s, -s, z)),
                                  m.editOm().add_vertex(Vec3d(s, s, z)), m.editOm().add_vertex(Vec3d(-s, s, z))};
    m.addTriangle(v[0], v[1], v[2]);
    m.addTriangle(v[0], v[2], v[3]);
  };
  add(0.0, 0.5);
  add(-1.0, 1.0);
  auto colour = [](int f) -> Rgb { return f < 2 ? Rgb{1, 0, 0} : Rgb{0, 1, 0}; };
  Image a = renderPreview(m, colour, 64, 48, Vec3d(0, 0, -1));
  Image b = renderPreview(m, colour, 64, 48, Vec3d(0, 0, -1));
  EXPECT_EQ(a.pixels, b.pixels);
  ASSERT_EQ(a.width, 64);
  ASSERT_EQ(a.channels, 3);
  EXPECT_FLOAT_EQ(a.at(32, 24, 0), 1.f);  // centre: the nearer red square, lit head-on
  EXPECT_FLOAT_EQ(a.at(32, 24, 1), 0.f);
  // Between the two squares' edges: green. Corner: background.
  EXPECT_FLOAT_EQ(a.at(32, 24 + 14, 1), 1.f);
  EXPECT_FLOAT_EQ(a.at(0, 0, 0), 1.f);
  EXPECT_FLOAT_EQ(a.at(0, 0, 1), 1.f);
  // Viewed from behind (+z), the green square hides the red one.
  Image back = renderPreview(m, colour, 64, 48, Vec3d(0, 0, 1));
  EXPECT_FLOAT_EQ(back.at(32, 24, 1), 1.f);
  EXPECT_FLOAT_EQ(back.at(32, 24, 0), 0.f);
  // PNG encode → decode with OIIO from memory.
  const std::string png = encodePng(a, false);
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  std::vector<unsigned char> buf(png.begin(), png.end());
  OIIO::Filesystem::IOMemReader mem(buf.data(), buf.size());
  auto in = OIIO::ImageInput::open("x.png", nullptr, &mem);
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().width, 64);
  EXPECT_EQ(in->spec().height, 48);
  std::vector<unsigned char> px(64 * 48 * 3);
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
  EXPECT_EQ(px[(24 * 64 + 32) * 3 + 0], 255);
  EXPECT_EQ(px[(24 * 64 + 32) * 3 + 1], 0);
  EXPECT_EQ(encodePng(a, false), png);
}

// Cut-out faces (material with an alpha map) carry their corner UVs and the index of their alpha map in
// PlyOptions::alphaMaps; the other faces an empty texcoord list and -1. Oracle: lodgraph's reader (UVs, and the
// per-face attributes after the new properties stay aligned) and a hand walk of the binary face records.
TEST(Ply, CutoutFacesCarryUvsAndAlphaMapIndex) {
  Mesh m;
  for (const char* mapPath : {"/maps/b.png", "/maps/a.png", ""}) {
    Material mat;
    mat.alphaMap.path = mapPath;
    m.materials.push_back(mat);
  }
  std::vector<TriMesh::VertexHandle> v;
  for (int q = 0; q < 3; ++q)
    for (int i = 0; i < 4; ++i) v.push_back(m.editOm().add_vertex({double(i & 1) + 2.0 * q, double(i >> 1), 0}));
  for (int q = 0; q < 3; ++q)
    for (int t = 0; t < 2; ++t) {
      const int b = 4 * q;
      auto f = t == 0 ? m.addTriangle(v[size_t(b)], v[size_t(b + 1)], v[size_t(b + 3)])
                      : m.addTriangle(v[size_t(b)], v[size_t(b + 3)], v[size_t(b + 2)]);
      ASSERT_TRUE(f.is_valid());
      m.material[f] = q;
      m.albedo[f] = {0.1f * float(f.idx()), 0.5f, 0.25f};
      int k = 0;
      for (auto h : m.om().fh_range(f)) {
        m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(0.1f * float(f.idx()) + 0.01f * float(k), 0.03f * float(k)));
        ++k;
      }
    }
  PlyOptions o;
  o.alphaMaps = {"/maps/a.png", "/maps/b.png"};
  const std::string bytes = writePlyBytes(m, o);
  EXPECT_NE(bytes.find("property list uchar float texcoord\nproperty int alpha_map\nend_header\n"), std::string::npos);
  EXPECT_EQ(writePlyBytes(m).find("texcoord"), std::string::npos) << "no alpha maps given: the version 1 layout";

  io::MeshSoup s = readPlySoup(bytes, "mem.ply");
  ASSERT_EQ(s.trianglesRead(), m.faceCount());
  for (auto f : m.om().faces()) {
    const size_t t = size_t(f.idx());
    const bool cut = t < 4;  // quads 0 and 1
    int k = 0;
    for (auto h : m.om().fh_range(f)) {
      const io::SoupCorner& c = s.corners[3 * t + size_t(k++)];
      if (cut) {
        ASSERT_GE(c.uv, 0);
        EXPECT_EQ(s.uvs[size_t(c.uv)], m.om().texcoord2D(h)) << "face " << t;
      } else {
        EXPECT_EQ(c.uv, -1) << "face " << t << " has no cut-out";
      }
    }
  }
  Mesh r = readPlyMesh(bytes, "mem.ply");
  for (auto f : m.om().faces()) EXPECT_EQ(r.albedo[f], m.albedo[f]);

  // The alpha_map values, walking the binary face records: uchar 3, 3 int, 13 float, uchar n, n float, int.
  size_t p = bytes.find("end_header\n") + 11 + 12 * m.vertexCount();
  std::vector<int32_t> maps;
  for (size_t f = 0; f < m.faceCount(); ++f) {
    ASSERT_EQ(uint8_t(bytes[p]), 3);
    p += 1 + 12 + 52;
    const size_t n = uint8_t(bytes[p]);
    p += 1 + 4 * n;
    int32_t k;
    std::memcpy(&k, bytes.data() + p, 4);
    p += 4;
    maps.push_back(k);
  }
  EXPECT_EQ(p, bytes.size());
  EXPECT_EQ(maps, (std::vector<int32_t>{1, 1, 0, 0, -1, -1}));  // b.png is index 1 of the sorted list
}
