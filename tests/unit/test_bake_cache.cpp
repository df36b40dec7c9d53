// Baking through the engine: the cache key covers texture contents and the OCIO config, and a
// texture edit re-bakes without recomputing anything geometric (ReadMesh, classification, collapses),
// re-baking only the faces of the materials that read the edited texture (per-item cache).
#include <array>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>

#include <OpenImageIO/imageio.h>

#include "asset/GenerateTree.hpp"
#include "bake/bake.hpp"
#include "lodgraph/lodgraph.hpp"
#include "mesh_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

const char* kGraph = R"({"version": 1, "vars": {"input": "", "ocio": ""}, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": "${input}"}},
  "bake": {"type": "BakeAttributes", "params": {"ocio_config": "${ocio}"}, "inputs": {"mesh": "read.mesh"}},
  "geometry": {"type": "ApplyCoverage", "inputs": {"mesh": "read.mesh", "coverage": "bake.coverage"}},
  "classify": {"type": "ClassifyMacroSurfaces", "params": {"resolution": 0.25}, "inputs": {"mesh": "geometry.mesh"}},
  "simplify": {"type": "Simplify", "params": {"resolution": 0.25}, "inputs": {"mesh": "classify.mesh"}},
  "replay": {"type": "PrefilterReplay", "inputs": {"record": "simplify.record", "mesh": "bake.mesh"}},
  "info": {"type": "MeshInfo", "inputs": {"mesh": "replay.mesh"}}}})";

std::set<std::string> computed(const RunReport& r) {
  std::set<std::string> s;
  for (auto& n : r.nodes)
    if (n.status == "computed") s.insert(n.id);
  return s;
}

RunReport run(const std::map<std::string, std::string>& sets, const std::string& cache, Value* replay = nullptr) {
  Graph g = parseGraph(kGraph, "", sets);
  RunOptions o;
  o.cacheDir = cache;
  Engine e(g, o);
  RunReport r = e.run();
  if (replay) *replay = e.output("replay", "mesh");
  return r;
}

// Rewrites an RGB(A) PNG with its colour channels scaled (alpha untouched).
void recolour(const std::string& path, float scale) {
  auto in = OIIO::ImageInput::open(path);
  ASSERT_TRUE(in);
  OIIO::ImageSpec spec = in->spec();
  std::vector<float> px(size_t(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()));
  in->close();
  for (size_t i = 0; i < px.size(); ++i)
    if (int(i % spec.nchannels) < 3) px[i] *= scale;
  auto out = OIIO::ImageOutput::create(path);
  OIIO::ImageSpec os(spec.width, spec.height, spec.nchannels, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(path, os));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}

}  // namespace

TEST(BakeCache, TextureEditRebakesButNothingGeometricRecomputes) {
  TempDir t;
  TreeParams p;
  p.branches = 3;
  p.twigs = 2;
  p.leavesPerTwig = 4;
  p.textureSize = 64;
  for (auto& f : generateTree(p, t / "asset").files) writeFileAtomic(f.path, f.bytes);
  std::map<std::string, std::string> sets{{"input", t / "asset/tree.obj"}};
  Value before, after, cold;
  EXPECT_EQ(computed(run(sets, t / "cache", &before)).size(), 7u);
  EXPECT_TRUE(computed(run(sets, t / "cache")).empty());

  recolour(t / "asset/tree_bark.png", 0.5f);  // colour-only edit: same alpha, other albedo
  RunReport r = run(sets, t / "cache", &after);
  // Baking recomputes (texture content is in its key); coverage is unchanged, so geometry, the
  // classification and the collapses stay cached; only the replayed pre-filtering follows.
  EXPECT_EQ(computed(r), (std::set<std::string>{"bake", "replay", "info"}));
  EXPECT_NE(r.find("bake")->reason.find("tree_bark.png changed"), std::string::npos) << r.find("bake")->reason;
  EXPECT_EQ(r.find("read")->status, "cached");
  // Per-item cache: only the bark's faces are re-baked; the other materials' items are loaded.
  EXPECT_EQ(r.find("bake")->itemsComputed, 1);
  EXPECT_GE(r.find("bake")->itemsCached, 1);

  // The edited result equals a cold run with the edited texture, byte for byte, and differs from before.
  run(sets, t / "cold", &cold);
  ByteWriter a, b, c;
  serializeMesh(*after.as<Mesh>(), a);
  serializeMesh(*cold.as<Mesh>(), b);
  serializeMesh(*before.as<Mesh>(), c);
  EXPECT_EQ(a.bytes(), b.bytes());
  EXPECT_NE(a.bytes(), c.bytes());
}

TEST(BakeCache, OcioConfigIsPartOfTheBakeKey) {
  LODGRAPH_REQUIRE_SHARED("ocio");
  TempDir t;
  TreeParams p;
  p.branches = 2;
  p.twigs = 1;
  p.leavesPerTwig = 2;
  p.textureSize = 32;
  for (auto& f : generateTree(p, t / "asset").files) writeFileAtomic(f.path, f.bytes);
  std::map<std::string, std::string> sets{{"input", t / "asset/tree.obj"}};
  run(sets, t / "cache");
  sets["ocio"] = lodgraph::test::sharedDir() + "/ocio/cg-config-v1.0.0_aces-v1.3_ocio-v2.1.ocio";
  RunReport r = run(sets, t / "cache");
  EXPECT_TRUE(computed(r).count("bake"));
  EXPECT_EQ(r.find("read")->status, "cached");
  EXPECT_EQ(r.find("classify")->status, "cached");  // coverage bytes do not depend on colour management
}

// Per-item caching inside bakeAttributes (bake.hpp "Items"): blocks of one material, keyed by the material,
// the contents of its textures and its faces' positions and UVs.
namespace {

struct MapCache {
  std::map<std::string, std::vector<uint8_t>> items;
  int computed = 0, loaded = 0;
  bake::ItemCache fn() {
    return [this](const Hash128& k, const std::function<std::vector<uint8_t>()>& make) {
      auto it = items.find(k.hex());
      if (it != items.end()) {
        ++loaded;
        return it->second;
      }
      ++computed;
      return items[k.hex()] = make();
    };
  }
};

void writeRgb(const std::string& path, int w, int h, const std::function<std::array<float, 3>(int, int)>& f) {
  std::vector<float> px(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      auto c = f(x, y);
      for (int k = 0; k < 3; ++k) px[(size_t(y) * w + x) * 3 + k] = c[k];
    }
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out);
  ASSERT_TRUE(out->open(path, OIIO::ImageSpec(w, h, 3, OIIO::TypeDesc::FLOAT)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}

// A strip of `n` disjoint triangles; faces alternate in runs between material 0 (texture a) and 1
// (texture b), so each material's faces are scattered over the face order.
Mesh twoMaterialStrip(int n, const std::string& a, const std::string& b) {
  Mesh m;
  Material ma, mb;
  ma.name = "a";
  ma.diffuseMap.path = a;
  mb.name = "b";
  mb.diffuseMap.path = b;
  mb.roughness = 0.3f;
  m.materials = {ma, mb};
  for (int i = 0; i < n; ++i) {
    const double x = i % 200, y = i / 200;
    auto v0 = m.editOm().add_vertex(OpenMesh::Vec3d(x, y, 0));
    auto v1 = m.editOm().add_vertex(OpenMesh::Vec3d(x + 0.9, y, 0));
    auto v2 = m.editOm().add_vertex(OpenMesh::Vec3d(x, y + 0.9, 0.1 * (i % 3)));
    auto f = m.addTriangle(v0, v1, v2);
    const float u = float(x) / 200.f, v = float(y) / 200.f;
    const OpenMesh::Vec2f uv[3] = {{u, v}, {u + 0.03f, v}, {u, v + 0.03f}};
    int k = 0;
    for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, uv[k++]);
    m.material[f] = (i / 7) % 3 == 0 ? 1 : 0;
  }
  return m;
}

using lodgraph::test::meshBytes;

}  // namespace

TEST(BakeItems, CachedItemsGiveTheBytesOfAFullBakeAndATextureEditRebakesOnlyItsMaterial) {
  TempDir t;
  const std::string a = t / "a.exr", b = t / "b.exr";
  writeRgb(a, 32, 32, [](int x, int y) { return std::array<float, 3>{0.1f + 0.02f * x, 0.5f, 0.01f * y}; });
  writeRgb(b, 16, 16, [](int x, int y) { return std::array<float, 3>{((x + y) % 2) ? 0.9f : 0.2f, 0.3f, 0.7f}; });
  // 40000 faces: material 0 has 26666 faces (2 items of <= 16384), material 1 has 13334 (1 item).
  Mesh m = twoMaterialStrip(40000, a, b);
  unsetenv("OCIO");
  auto cfg = color::loadColorConfig("");
  bake::BakeOptions o;
  o.maxSamples = 4;
  Interrupter intr;
  MapCache cache;
  const bake::ItemCache fn = cache.fn();

  auto plain = bake::bakeAttributes(m, *cfg, o, intr);
  EXPECT_EQ(plain.items, 3u);
  EXPECT_EQ(plain.itemsBaked, 3u);
  auto first = bake::bakeAttributes(m, *cfg, o, intr, &fn);
  EXPECT_EQ(cache.computed, 6);  // two items per face block: colour and SGGX
  EXPECT_EQ(first.itemsBaked, 3u);  // one pass per block computes both
  EXPECT_EQ(meshBytes(first.mesh), meshBytes(plain.mesh));
  EXPECT_EQ(first.samples, plain.samples);

  // Nothing changed: every item from the cache, same bytes.
  auto again = bake::bakeAttributes(m, *cfg, o, intr, &fn);
  EXPECT_EQ(again.itemsBaked, 0u);
  EXPECT_EQ(cache.loaded, 6);
  EXPECT_EQ(meshBytes(again.mesh), meshBytes(plain.mesh));
  EXPECT_EQ(again.coverage, plain.coverage);

  // Edit texture b: only material 1's item is re-baked, and the result equals a bake without any cache.
  writeRgb(b, 16, 16, [](int x, int y) { return std::array<float, 3>{((x + y) % 2) ? 0.4f : 0.8f, 0.6f, 0.1f}; });
  const int computedBeforeEdit = cache.computed;
  auto edited = bake::bakeAttributes(m, *cfg, o, intr, &fn);
  EXPECT_EQ(edited.itemsBaked, 1u);
  // b is a diffuse map, not an alpha source: only material 1's colour item is new, its SGGX item is reused.
  EXPECT_EQ(cache.computed - computedBeforeEdit, 1);
  auto coldEdited = bake::bakeAttributes(m, *cfg, o, intr);
  EXPECT_EQ(meshBytes(edited.mesh), meshBytes(coldEdited.mesh));
  EXPECT_NE(meshBytes(edited.mesh), meshBytes(plain.mesh));
  size_t changedA = 0, changedB = 0;
  for (auto f : m.om().faces()) {
    const bool differs = edited.mesh.albedo[f] != plain.mesh.albedo[f];
    (m.material[f] == 1 ? changedB : changedA) += differs;
  }
  EXPECT_EQ(changedA, 0u);
  EXPECT_GT(changedB, 13000u);
  for (auto f : m.om().faces())  // the SGGX does not read the diffuse map here
    ASSERT_EQ(edited.mesh.sggx[f], plain.mesh.sggx[f]) << f.idx();

  // Moving one vertex of a material-0 face re-bakes only the item holding that face.
  Mesh moved = m;
  moved.editOm().set_point(TriMesh::VertexHandle(1), moved.om().point(TriMesh::VertexHandle(1)) + OpenMesh::Vec3d(0, 0, 0.5));
  const int computedBeforeMove = cache.computed;
  auto mv = bake::bakeAttributes(moved, *cfg, o, intr, &fn);
  EXPECT_EQ(mv.itemsBaked, 1u);
  EXPECT_EQ(cache.computed - computedBeforeMove, 2);  // both parts of that block, in one pass
  EXPECT_EQ(meshBytes(mv.mesh), meshBytes(bake::bakeAttributes(moved, *cfg, o, intr).mesh));

  // A bake option is part of every key.
  o.sggxEpsilon = 2e-4;
  EXPECT_EQ(bake::bakeAttributes(m, *cfg, o, intr, &fn).itemsBaked, 3u);
}

// When the diffuse map is also the alpha source, the SGGX (alpha-weighted) reads it too: an edit of that
// texture's alpha re-bakes both items of its material, and the result is the bytes of a bake without cache.
TEST(BakeItems, EditOfAnAlphaSourceDiffuseMapRebakesTheSggxItemToo) {
  TempDir t;
  const std::string a = t / "leaf.exr";
  auto writeRgba = [&](float phase) {
    const int w = 16, h = 16;
    std::vector<float> px(size_t(w) * h * 4);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        float* p = &px[(size_t(y) * w + x) * 4];
        p[0] = 0.2f + 0.03f * x;
        p[1] = 0.6f;
        p[2] = 0.1f;
        p[3] = ((x + y) % 3 == 0) == (phase > 0) ? 1.f : 0.f;  // alpha pattern flips with phase
      }
    auto out = OIIO::ImageOutput::create(a);
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open(a, OIIO::ImageSpec(w, h, 4, OIIO::TypeDesc::FLOAT)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
    out->close();
  };
  writeRgba(1.f);
  Mesh m = twoMaterialStrip(3000, a, a);
  for (auto& mt : m.materials) {
    mt.alphaMap.path = a;      // alpha from the diffuse map's alpha
    mt.alphaCutoff = 0.5f;     // alpha-tested: the SGGX is the mean over covered samples only
  }
  // (The item count below is what fails if the SGGX key ignored the diffuse map of an alpha source.)
  unsetenv("OCIO");
  auto cfg = color::loadColorConfig("");
  bake::BakeOptions o;
  o.minSamples = o.maxSamples = 16;
  Interrupter intr;
  MapCache cache;
  const bake::ItemCache fn = cache.fn();
  auto first = bake::bakeAttributes(m, *cfg, o, intr, &fn);
  EXPECT_EQ(cache.computed, 4);  // 2 blocks (one per material) x {colour, SGGX}
  EXPECT_EQ(meshBytes(first.mesh), meshBytes(bake::bakeAttributes(m, *cfg, o, intr).mesh));
  writeRgba(-1.f);
  const int before = cache.computed;
  auto edited = bake::bakeAttributes(m, *cfg, o, intr, &fn);
  EXPECT_EQ(cache.computed - before, 4);  // the alpha source changed: colour and SGGX items of both materials
  auto cold = bake::bakeAttributes(m, *cfg, o, intr);
  EXPECT_EQ(meshBytes(edited.mesh), meshBytes(cold.mesh));
  EXPECT_NE(edited.coverage, first.coverage);
}
