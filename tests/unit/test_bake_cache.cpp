// Baking through the engine: the cache key covers texture contents and the OCIO config, and a
// texture edit re-bakes without recomputing anything geometric (ReadMesh, classification, collapses).
#include <filesystem>
#include <fstream>

#include <OpenImageIO/imageio.h>

#include "asset/GenerateTree.hpp"
#include "lodgraph/lodgraph.hpp"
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
