// ExportObj / lodexport::writeObj with cut-outs (issue 8: the LoD mesh's alpha-mapped faces keep their cut-out,
// as the evaluation renders them). Oracle: lodgraph's own OBJ reader (an independent parser of what was written):
// the re-read mesh has the same positions and face order, each alpha-mapped face the same corner UVs and a material
// whose map_d resolves to the very same alpha map file with the input material's opacity, and every other face a
// material whose d is the mean coverage of its group. The coverage mode writes neither UVs nor textures.
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "export/lod_export.hpp"
#include "io/obj_reader.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

// Two disjoint quads: faces 0-1 use material 0 (alpha map `alphaPath`, opacity 0.8), faces 2-3 material 1 (none);
// face 4 has no material. Corner UVs are distinct per corner so that a permutation would be seen.
Mesh twoCards(const std::string& alphaPath) {
  Mesh m;
  m.colorSpace = "lin_rec709";
  Material leaf;
  leaf.name = "leaf";
  leaf.opacity = 0.8f;
  leaf.alphaCutoff = 0.5f;
  leaf.alphaMap.path = alphaPath;
  Material bark;
  bark.name = "bark";
  m.materials = {leaf, bark};
  std::vector<TriMesh::VertexHandle> v;
  for (int q = 0; q < 2; ++q)
    for (int i = 0; i < 4; ++i) v.push_back(m.editOm().add_vertex({double(i & 1) + 3.0 * q, double(i >> 1), 0.25 * q}));
  v.push_back(m.editOm().add_vertex({7, 0, 0}));
  v.push_back(m.editOm().add_vertex({8, 0, 0}));
  v.push_back(m.editOm().add_vertex({7, 1, 0}));
  const int tris[5][3] = {{0, 1, 3}, {0, 3, 2}, {4, 5, 7}, {4, 7, 6}, {8, 9, 10}};
  const float cov[5] = {0.3f, 0.6f, 0.25f, 0.75f, 0.5f};
  for (int t = 0; t < 5; ++t) {
    auto f = m.addTriangle(v[size_t(tris[t][0])], v[size_t(tris[t][1])], v[size_t(tris[t][2])]);
    EXPECT_TRUE(f.is_valid());
    m.material[f] = t < 2 ? 0 : t < 4 ? 1 : -1;
    m.coverage[f] = cov[t];
    m.albedo[f] = {0.2f, 0.4f, 0.1f};  // one albedo bucket: groups split by material only
    int k = 0;
    for (auto h : m.om().fh_range(f)) {
      m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(0.125f * float(t) + 0.01f * float(k), 0.5f - 0.1f * float(k)));
      ++k;
    }
  }
  return m;
}

void writeFile(const fs::path& p, const std::string& s) {
  std::ofstream o(p, std::ios::binary);
  o << s;
}

}  // namespace

TEST(ExportObj, CutoutFacesKeepUvsAndAlphaMapThroughAReRead) {
  TempDir tmp;
  const fs::path tex = tmp.path / "textures" / "leaf.png";
  fs::create_directories(tex.parent_path());
  writeFile(tex, "not decoded by the writer or the OBJ reader");
  const fs::path outDir = tmp.path / "out" / "lod";
  fs::create_directories(outDir);
  const Mesh m = twoCards(tex.string());
  lodexport::ObjCutouts cut{outDir.string()};
  auto files = lodexport::writeObj(m, "lod0.mtl", 32, &cut);
  EXPECT_EQ(files.cutoutFaces, 2u);
  // Relative to the OBJ's folder, so the folder tree can be moved with its textures.
  EXPECT_NE(files.mtl.find("map_d ../../textures/leaf.png\n"), std::string::npos) << files.mtl;
  writeFile(outDir / "lod0.obj", files.obj);
  writeFile(outDir / "lod0.mtl", files.mtl);

  Interrupter intr;
  io::MeshSoup s = io::readObj((outDir / "lod0.obj").string(), intr);
  ASSERT_EQ(s.trianglesRead(), m.faceCount());
  ASSERT_EQ(s.positions.size(), m.vertexCount());
  for (size_t i = 0; i < s.positions.size(); ++i) EXPECT_EQ(s.positions[i], m.om().point(TriMesh::VertexHandle(int(i))));
  std::set<int32_t> cutoutMats;
  for (auto f : m.om().faces()) {
    const size_t t = size_t(f.idx());
    const int32_t mi = s.triMaterial[t];
    ASSERT_GE(mi, 0);
    ASSERT_LT(size_t(mi), s.materials.size());
    const Material& rm = s.materials[size_t(mi)];
    int k = 0;
    for (auto h : m.om().fh_range(f)) {
      const io::SoupCorner& c = s.corners[3 * t + size_t(k)];
      EXPECT_EQ(c.position, m.om().to_vertex_handle(h).idx());
      if (t < 2) {
        ASSERT_GE(c.uv, 0) << "face " << t << " corner " << k;
        EXPECT_EQ(s.uvs[size_t(c.uv)], m.om().texcoord2D(h)) << "face " << t << " corner " << k;
      } else {
        EXPECT_EQ(c.uv, -1) << "face " << t << " has no cut-out and gets no UVs";
      }
      ++k;
    }
    if (t < 2) {
      cutoutMats.insert(mi);
      EXPECT_EQ(fs::path(rm.alphaMap.path), tex) << rm.name;
      EXPECT_FLOAT_EQ(rm.opacity, 0.8f);
    } else {
      EXPECT_TRUE(rm.alphaMap.path.empty()) << rm.name;
      // Faces 2-4 (no alpha map; one albedo bucket) form one group: mean coverage (0.25 + 0.75 + 0.5) / 3.
      EXPECT_NEAR(rm.opacity, 0.5f, 1e-6f) << rm.name;
    }
  }
  EXPECT_EQ(cutoutMats.size(), 1u);
  EXPECT_EQ(s.uvs.size(), 6u);  // the two cut-out faces' six corner UVs are all distinct in this fixture
}

TEST(ExportObj, CoverageModeWritesNoUvsOrTextures) {
  TempDir tmp;
  const Mesh m = twoCards((tmp.path / "leaf.png").string());
  auto files = lodexport::writeObj(m, "x.mtl", 32, nullptr);
  EXPECT_EQ(files.cutoutFaces, 0u);
  EXPECT_EQ(files.obj.find("\nvt "), std::string::npos);
  EXPECT_EQ(files.obj.find('/'), std::string::npos);
  EXPECT_EQ(files.mtl.find("map_d"), std::string::npos);
  // One albedo bucket and no cut-outs: a single material with the mean coverage of all five faces.
  EXPECT_EQ(files.materials, 1u);
  EXPECT_NE(files.mtl.find("d 0.48\n"), std::string::npos) << files.mtl;
}

TEST(ExportObj, SharedCornerUvsAreWrittenOnce) {
  // A card whose two triangles share the diagonal's UVs: 4 distinct vt for 6 corner uses.
  TempDir tmp;
  Mesh m;
  Material leaf;
  leaf.name = "leaf";
  leaf.alphaMap.path = (tmp.path / "a.png").string();
  m.materials = {leaf};
  TriMesh::VertexHandle v[4];
  for (int i = 0; i < 4; ++i) v[i] = m.editOm().add_vertex({double(i & 1), double(i >> 1), 0});
  const int tris[2][3] = {{0, 1, 3}, {0, 3, 2}};
  for (auto& tr : tris) {
    auto f = m.addTriangle(v[tr[0]], v[tr[1]], v[tr[2]]);
    m.material[f] = 0;
    for (auto h : m.om().fh_range(f)) {
      const int i = m.om().to_vertex_handle(h).idx();
      m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(float(i & 1), float(i >> 1)));
    }
  }
  lodexport::ObjCutouts cut{tmp.path.string()};
  auto files = lodexport::writeObj(m, "x.mtl", 32, &cut);
  size_t vt = 0;
  for (size_t p = files.obj.find("\nvt "); p != std::string::npos; p = files.obj.find("\nvt ", p + 1)) ++vt;
  EXPECT_EQ(vt, 4u);
  EXPECT_NE(files.mtl.find("map_d a.png\n"), std::string::npos) << files.mtl;
}
