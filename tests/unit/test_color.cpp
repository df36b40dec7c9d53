// Colour management: config selection, per-texture colour-space rules, texel conversion before
// averaging, with lodgraph's built-in config and the ASWF CG / studio configs.
#include <cmath>
#include <cstdlib>
#include <fstream>

#include <OpenImageIO/imageio.h>

#include "bake/bake.hpp"
#include "color/color_config.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;
namespace OCIO = OCIO_NAMESPACE;

namespace {
std::string cgConfig() { return test::sharedDir() + "/ocio/cg-config-v1.0.0_aces-v1.3_ocio-v2.1.ocio"; }
std::string studioConfig() { return test::sharedDir() + "/ocio/studio-config-v1.0.0_aces-v1.3_ocio-v2.1.ocio"; }

// 8-bit RGB PNG: left half value a, right half value b (0..255).
void writePng(const std::string& path, int a, int b) {
  const int W = 16, H = 16;
  std::vector<unsigned char> px(W * H * 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) px[(y * W + x) * 3 + c] = (unsigned char)(x < W / 2 ? a : b);
  auto out = OIIO::ImageOutput::create(path);
  OIIO::ImageSpec spec(W, H, 3, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(path, spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
  out->close();
}

// A unit quad (two triangles) over the whole texture, material 0 with the diffuse map.
Mesh quad(const std::string& tex) {
  Mesh m;
  TriMesh::VertexHandle v[4];
  const Vec3d P[4] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  for (int i = 0; i < 4; ++i) v[i] = m.editOm().add_vertex(P[i]);
  for (auto f : {m.addTriangle(v[0], v[1], v[2]), m.addTriangle(v[0], v[2], v[3])}) {
    m.material[f] = 0;
    for (auto h : m.om().fh_range(f)) {
      auto p = m.om().point(m.om().to_vertex_handle(h));
      m.editOm().set_texcoord2D(h, Vec2f(float(p[0]), float(p[1])));
    }
  }
  Material mat;
  mat.name = "m";
  mat.diffuse = {1, 1, 1};
  mat.diffuseMap.path = tex;
  m.materials = {mat};
  return m;
}

float ocioConvert(const color::ColorConfig& cfg, const char* from, float v) {
  auto cpu = cfg.config->getProcessor(from, cfg.sceneLinear.c_str())->getDefaultCPUProcessor();
  float rgb[3] = {v, v, v};
  cpu->applyRGB(rgb);
  return rgb[0];
}

float meanAlbedo(const bake::BakeResult& r) {
  double s = 0;
  for (auto f : r.mesh.om().faces()) s += r.mesh.albedo[f][1];
  return float(s / r.mesh.faceCount());
}
}  // namespace

TEST(Color, BuiltinConfigDecodesSrgbBeforeAveraging) {
  unsetenv("OCIO");
  auto cfg = color::loadColorConfig("");
  EXPECT_EQ(cfg->source, "built-in");
  EXPECT_EQ(cfg->sceneLinear, "lin_rec709");
  test::TempDir d;
  writePng(d / "half.png", 0, 255);  // half black, half white (sRGB)
  writePng(d / "grey.png", 128, 128);
  Interrupter intr;
  bake::BakeOptions o;
  o.minSamples = o.maxSamples = 256;
  auto srgbDecode = [](double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); };
  auto g = bake::bakeAttributes(quad(d / "grey.png"), *cfg, o, intr);
  EXPECT_NEAR(meanAlbedo(g), srgbDecode(128 / 255.0), 1e-5);
  EXPECT_NEAR(meanAlbedo(g), ocioConvert(*cfg, "srgb_tx", 128 / 255.f), 1e-6);
  // Averaging linear values: (0 + 1) / 2 = 0.5, not decode(0.5) ≈ 0.214.
  auto h = bake::bakeAttributes(quad(d / "half.png"), *cfg, o, intr);
  EXPECT_NEAR(meanAlbedo(h), 0.5, 0.01);
  EXPECT_EQ(h.mesh.colorSpace, "lin_rec709");
}

TEST(Color, CgConfigGreySrgbTexelBakesToAcescg) {
  LODGRAPH_REQUIRE_SHARED("ocio");
  auto cfg = color::loadColorConfig(cgConfig());
  EXPECT_EQ(cfg->sceneLinear, "ACEScg");
  test::TempDir d;
  writePng(d / "grey.png", 128, 128);
  Interrupter intr;
  bake::BakeOptions o;
  o.albedoColorSpace = "sRGB - Texture";
  auto r = bake::bakeAttributes(quad(d / "grey.png"), *cfg, o, intr);
  const float want = ocioConvert(*cfg, "sRGB - Texture", 128 / 255.f);
  EXPECT_NEAR(meanAlbedo(r), want, 1e-5);
  EXPECT_NEAR(want, 0.214, 0.005);
  EXPECT_EQ(r.mesh.colorSpace, "ACEScg");
  ASSERT_FALSE(r.textures.empty());
  EXPECT_EQ(r.textures[0].reason, "param");
  // Without a param or matching rule: the texture_paint role (ACEScct in this config).
  auto r2 = bake::bakeAttributes(quad(d / "grey.png"), *cfg, {}, intr);
  EXPECT_EQ(r2.textures[0].colorSpace, "ACEScct");
  EXPECT_EQ(r2.textures[0].reason, "role texture_paint");
  EXPECT_NEAR(meanAlbedo(r2), ocioConvert(*cfg, "ACEScct", 128 / 255.f), 1e-5);
  // An unknown explicit colour space is a param error.
  o.albedoColorSpace = "no such space";
  EXPECT_THROW(bake::bakeAttributes(quad(d / "grey.png"), *cfg, o, intr), ParamError);
}

TEST(Color, PathSearchFileRulePicksSpaceFromName) {
  LODGRAPH_REQUIRE_SHARED("ocio");
  test::TempDir d;
  // The CG config with a path-search rule added before the Default rule.
  auto base = OCIO::Config::CreateFromFile(cgConfig().c_str());
  auto ed = base->createEditableCopy();
  auto rules = ed->getFileRules()->createEditableCopy();
  rules->insertPathSearchRule(0);
  ed->setFileRules(rules);
  {
    std::ofstream out(d / "rules.ocio");
    ed->serialize(out);
  }
  auto cfg = color::loadColorConfig(d / "rules.ocio");
  writePng(d / "albedo_srgb_tx.png", 128, 128);
  writePng(d / "albedo_plain.png", 128, 128);
  Interrupter intr;
  auto r = bake::bakeAttributes(quad(d / "albedo_srgb_tx.png"), *cfg, {}, intr);
  EXPECT_EQ(r.textures[0].colorSpace, "sRGB - Texture");
  EXPECT_EQ(r.textures[0].reason.rfind("file rule", 0), 0u) << r.textures[0].reason;
  EXPECT_NEAR(meanAlbedo(r), ocioConvert(*cfg, "sRGB - Texture", 128 / 255.f), 1e-5);
  // No colour-space name in the file name: only the Default rule matches → texture_paint role.
  auto r2 = bake::bakeAttributes(quad(d / "albedo_plain.png"), *cfg, {}, intr);
  EXPECT_EQ(r2.textures[0].reason, "role texture_paint");
}

TEST(Color, StudioConfigEnvVarCacheIdAndOcioUris) {
  LODGRAPH_REQUIRE_SHARED("ocio");
  setenv("OCIO", studioConfig().c_str(), 1);
  auto cfg = color::loadColorConfig("");
  unsetenv("OCIO");
  EXPECT_EQ(cfg->source, "$OCIO " + studioConfig());
  EXPECT_EQ(cfg->sceneLinear, "ACEScg");
  test::TempDir d;
  writePng(d / "grey.png", 128, 128);
  Interrupter intr;
  bake::BakeOptions o;
  o.albedoColorSpace = "srgb_tx";  // alias of "sRGB - Texture"
  auto r = bake::bakeAttributes(quad(d / "grey.png"), *cfg, o, intr);
  EXPECT_NEAR(meanAlbedo(r), ocioConvert(*cfg, "sRGB - Texture", 128 / 255.f), 1e-5);
  // Cache ids differ between configs (they key the bake).
  auto cg = color::loadColorConfig(cgConfig());
  EXPECT_NE(cg->cacheId, cfg->cacheId);
  EXPECT_NE(cg->cacheId, color::loadColorConfig("")->cacheId);
  try {
    color::loadColorConfig("ocio://default");
    FAIL() << "ocio:// accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("2.2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(color::loadColorConfig(d / "missing.ocio"), InputError);
}
