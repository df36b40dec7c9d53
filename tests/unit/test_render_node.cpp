// Render + CompareRenders through the engine (issue 8): an alpha-textured OBJ rendered as the
// reference (alpha map at the hit UV) and as its baked per-face coverage; identical cameras via
// MeshInfo's bounds; metrics, files, cache round trip of the Renders value and texture hashing.
#include <filesystem>
#include <fstream>

#include <OpenImageIO/imageio.h>

#include "lodgraph/lodgraph.hpp"
#include "render/compare.hpp"
#include "render/render_io.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

const char* kGraph = R"({"version": 1, "vars": {"input": "", "out": ""}, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": "${input}"}},
  "bake": {"type": "BakeAttributes", "inputs": {"mesh": "read.mesh"}},
  "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}},
  "ref": {"type": "Render", "params": {"image_size": 48, "spp": 16, "path": "${out}/ref"},
          "inputs": {"mesh": "bake.mesh", "frame": "info.info"}},
  "lod": {"type": "Render", "params": {"image_size": 48, "spp": 16, "alpha": "faces", "path": "${out}/lod"},
          "inputs": {"mesh": "bake.mesh", "frame": "info.info"}},
  "cmp": {"type": "CompareRenders", "params": {"path": "${out}/diff"}, "inputs": {"reference": "ref.images", "lod": "lod.images"}}}})";

void writeStripes(const std::string& path, int opaqueStripes) {
  const int W = 64;
  std::vector<unsigned char> px(W * W * 4);
  for (int y = 0; y < W; ++y)
    for (int x = 0; x < W; ++x) {
      unsigned char* p = &px[(y * W + x) * 4];
      p[0] = 40; p[1] = 160; p[2] = 60;
      p[3] = (x / 8) < opaqueStripes ? 255 : 0;
    }
  auto out = OIIO::ImageOutput::create(path);
  OIIO::ImageSpec spec(W, W, 4, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out && out->open(path, spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()));
  out->close();
}

void writeAsset(const std::string& dir) {
  fs::create_directories(dir);
  std::ofstream(dir + "/leaf.mtl") << "newmtl leaf\nKd 1 1 1\nmap_Kd stripes.png\nmap_d stripes.png\n";
  // Two crossed unit quads (a billboard pair), both mapped to the full texture.
  std::ofstream(dir + "/leaf.obj") << "mtllib leaf.mtl\n"
                                      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                      "v 0.5 0 -0.5\nv 0.5 0 0.5\nv 0.5 1 0.5\nv 0.5 1 -0.5\n"
                                      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                      "usemtl leaf\nf 1/1 2/2 3/3 4/4\nf 5/1 6/2 7/3 8/4\n";
  writeStripes(dir + "/stripes.png", 3);
}

std::set<std::string> computed(const RunReport& r) {
  std::set<std::string> s;
  for (auto& n : r.nodes)
    if (n.status == "computed") s.insert(n.id);
  return s;
}

}  // namespace

TEST(RenderNode, ReferenceVersusBakedCoverageThroughTheEngine) {
  TempDir t;
  writeAsset(t / "asset");
  std::map<std::string, std::string> sets{{"input", t / "asset/leaf.obj"}, {"out", t / "out"}};
  Graph g = parseGraph(kGraph, "", sets);
  RunOptions o;
  o.cacheDir = t / "cache";

  Json table;
  {
    Engine e(g, o);
    RunReport r = e.run();
    EXPECT_EQ(computed(r).size(), 6u);
    table = e.output("cmp", "table").as<Table>()->data;
    auto ref = e.output("ref", "images").as<render::RenderImages>();
    ASSERT_EQ(ref->cameras.size(), 10u);
    // The baked coverage smears the stripes (3/8 per face): per pixel it differs from the
    // alpha-tested reference, but the expected total coverage is the same (no bias).
    const double bias = table["pooled"]["coverage_bias"].get<double>();
    EXPECT_LT(std::abs(bias), 0.03) << table.dump();
    EXPECT_GT(table["mean"]["coverage_error"].get<double>(), 0.1) << table.dump();
    ASSERT_EQ(table["cameras"].size(), 10u);
  }
  // Files: EXR + PNG per camera for both renders, one heat map per camera.
  for (const char* p : {"ref", "lod"})
    for (int i = 0; i < 10; ++i) {
      char s[16];
      std::snprintf(s, sizeof s, "_%02d", i);
      EXPECT_TRUE(fs::exists(t / (std::string("out/") + p + s + ".exr")));
      EXPECT_TRUE(fs::exists(t / (std::string("out/") + p + s + ".png")));
    }
  EXPECT_TRUE(fs::exists(t / "out/diff_09.png"));
  // The EXR holds the shaded RGBA with A = the coverage.
  {
    std::ifstream in(t / "out/ref_00.exr", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    Image im = render::decodeImage(bytes, "exr");
    EXPECT_EQ(im.channels, 4);
    double a = 0;
    for (size_t i = 0; i < size_t(im.width) * im.height; ++i) a += im.pixels[i * 4 + 3];
    EXPECT_GT(a, 10.0);
  }
  // Cached re-run (Renders values come back from the disk cache, the comparison is identical).
  {
    Engine e(g, o);
    RunReport r = e.run();
    EXPECT_TRUE(computed(r).empty());
    EXPECT_EQ(e.output("cmp", "table").as<Table>()->data, table);
  }
  // Editing the alpha texture (more opaque stripes) recomputes the renders (texture in the key).
  writeStripes(t / "asset/stripes.png", 5);
  {
    Engine e(g, o);
    RunReport r = e.run();
    auto c = computed(r);
    EXPECT_TRUE(c.count("ref")) << "alpha texture edit must re-render the reference";
  }
}

TEST(RenderNode, BadInputsAreLocatedErrors) {
  const char* text = R"({"version": 1, "nodes": {
    "r": {"type": "Render", "params": {"image_size": 16}}}})";
  Graph g = parseGraph(text, "");
  Engine e(g, RunOptions{});
  try {
    e.run();
    FAIL() << "rendering nothing must fail";
  } catch (const Error& err) {
    EXPECT_EQ(err.exitCode(), kExitInvalid);
    EXPECT_NE(std::string(err.what()).find("connect a mesh"), std::string::npos) << err.what();
  }
}
