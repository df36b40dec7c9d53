// Voxelize's texture alpha test (paper Sec. 5.2 occlusion by ray casting, with the alpha of cut-out
// leaves looked up at the hit UV as the reference renders do): per-voxel Pocc of half-transparent quads,
// crossed quads sharing a mask against cropped opaque geometry, MASK cutoff and opacity rules, thread-count
// invariance, and the cache key (a colour-only edit of an RGBA texture keeps Voxelize cached, an alpha
// edit re-runs it).
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>

#include <OpenImageIO/imageio.h>
#include <tbb/global_control.h>

#include "common/alpha_maps.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"
#include "voxel_scenes.hpp"
#include "voxel/Voxelize.hpp"
#include "voxel/ray_voxelizer.hpp"

using namespace lodgraph;
using namespace lodgraph::voxel;
using lodgraph::test::TempDir;
using lodgraph::test::totalMass;
namespace fs = std::filesystem;

namespace {

// Writes a W x H RGBA 8-bit PNG; alpha(col, row) in [0,1] (row 0 = the image's top = v 1), colour from rgb.
void writeRgba(const std::string& path, int W, int H, const std::function<float(int, int)>& alphaAt,
               const std::function<std::array<float, 3>(int, int)>& rgb) {
  std::vector<float> px(size_t(W) * H * 4);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      auto c = rgb(x, y);
      float* p = &px[(size_t(y) * W + x) * 4];
      p[0] = c[0], p[1] = c[1], p[2] = c[2], p[3] = alphaAt(x, y);
    }
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out) << path;
  OIIO::ImageSpec spec(W, H, 4, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:UnassociatedAlpha", 1);
  ASSERT_TRUE(out->open(path, spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}
std::array<float, 3> green(int, int) { return {0.2f, 0.6f, 0.1f}; }

// Adds the quad a-b-c-d (two triangles a b c, a c d) with corner UVs ua..ud and material mi.
void addQuad(Mesh& m, OpenMesh::Vec3d a, OpenMesh::Vec3d b, OpenMesh::Vec3d c, OpenMesh::Vec3d d, OpenMesh::Vec2f ua,
             OpenMesh::Vec2f ub, OpenMesh::Vec2f uc, OpenMesh::Vec2f ud, int mi) {
  TriMesh::VertexHandle v[4] = {m.editOm().add_vertex(a), m.editOm().add_vertex(b), m.editOm().add_vertex(c), m.editOm().add_vertex(d)};
  const OpenMesh::Vec2f uv[4] = {ua, ub, uc, ud};
  for (auto tri : {std::array<int, 3>{0, 1, 2}, std::array<int, 3>{0, 2, 3}}) {
    auto f = m.addTriangle(v[tri[0]], v[tri[1]], v[tri[2]]);
    ASSERT_TRUE(f.is_valid());
    m.material[f] = mi;
    for (auto h : m.om().fh_range(f))
      for (int k = 0; k < 4; ++k)
        if (m.om().to_vertex_handle(h) == v[k]) m.editOm().set_texcoord2D(h, uv[k]);
  }
}

Material leafMaterial(const std::string& png, float opacity = 1.f, float cutoff = -1.f) {
  Material mt;
  mt.name = "leaf";
  mt.diffuseMap.path = png;
  mt.alphaMap.path = png;
  mt.opacity = opacity;
  mt.alphaCutoff = cutoff;
  return mt;
}

// The axis-aligned square [0,L]^2 at height z, UV (x/L, y/L).
void addSquare(Mesh& m, double L, double z, int mi) {
  addQuad(m, {0, 0, z}, {L, 0, z}, {L, L, z}, {0, L, z}, {0, 0}, {1, 0}, {1, 1}, {0, 1}, mi);
}

VoxelHits voxelizeMesh(const Mesh& m, bool texture, const VoxelizeParams& p, const FaceData* cov = nullptr) {
  std::shared_ptr<const alpha::AlphaMaps> maps;
  if (texture) maps = std::make_shared<const alpha::AlphaMaps>(m);
  auto soup = buildVoxelSoup(m, VoxelFaceSelection::All, cov, nullptr, maps);
  Interrupter intr;
  return voxelize(soup, p, intr);
}

std::map<std::array<int32_t, 3>, double> poccMap(const VoxelHits& h) {
  std::map<std::array<int32_t, 3>, double> m;
  for (size_t v = 0; v < h.voxelCount(); ++v) m[h.coords[v]] = double(h.hits[v]) / h.rays[v];
  return m;
}

bool sameRecord(const VoxelHits& a, const VoxelHits& b) {
  return a.coords == b.coords && a.rays == b.rays && a.hits == b.hits && a.begin == b.begin && a.faces == b.faces &&
         a.counts == b.counts;
}

}  // namespace

// A square whose texture is opaque in (nearly) the quadrant u >= 1/2, v <= 1/2 only (the image's lower right;
// its last column and row stay transparent so the periodic wrap does not blend opaque texels into the other
// borders): with alpha = texture the voxels whose ray support lies outside the opaque region get Pocc = 0, those
// whose support lies inside it exactly the opaque square's records (a = 1 accepts every hit), and the total
// optical mass is the opaque fraction (31/64)^2 of the opaque square's (Sec. 5.3: sum_i Pocc_i is proportional to
// the covered area). Coverage mode (the face means) spreads the mass over the whole triangle instead.
TEST(VoxelAlpha, HalfTransparentTexturePerVoxel) {
  TempDir dir;
  const std::string png = dir / "quadrant.png";
  writeRgba(png, 64, 64, [](int x, int y) { return x >= 32 && x < 63 && y >= 32 && y < 63 ? 1.f : 0.f; }, green);
  const double L = 16, z = 4.1, r = 0.5;
  Mesh tex, opaque;
  tex.materials = {leafMaterial(png)};
  addSquare(tex, L, z, 0);
  addSquare(opaque, L, z, -1);
  // Coverage mode gets the true face means: the opaque region lies in triangle (0,0)-(L,0)-(L,L) (below the
  // diagonal), 2 (31/64)^2 of its area; triangle (0,0)-(L,L)-(0,L) is transparent.
  const double frac = (31.0 / 64) * (31.0 / 64);
  FaceData cov;
  cov.name = "coverage";
  cov.components = 1;
  cov.values = {float(2 * frac), 0.f};
  VoxelizeParams p;
  p.voxelSize = r;
  p.rays = 128;
  const VoxelHits ht = voxelizeMesh(tex, true, p), ho = voxelizeMesh(opaque, false, p), hc = voxelizeMesh(tex, false, p, &cov);
  ASSERT_GT(ho.voxelCount(), 0u);
  const auto pt = poccMap(ht), po = poccMap(ho);
  const double reach = originSupport(Sampling::Random, r) + r;  // ray points lie within this of the centre (inf-norm)
  const double ramp = 0.5 * L / 64;                              // bilinear blend: half a texel around x = y = L/2
  int zeroChecked = 0, opaqueChecked = 0;
  for (auto& [c, occ] : po) {
    auto ctr = voxelCentre(c, p.origin, r);
    const bool outside = ctr[0] + reach < L / 2 - ramp || ctr[1] - reach > L / 2 + ramp;
    const bool inside = ctr[0] - reach > L / 2 + ramp && ctr[0] + reach < L * 63 / 64 - ramp &&
                        ctr[1] + reach < L / 2 - ramp && ctr[1] - reach > L / 64 + ramp;
    auto it = pt.find(c);
    const double t = it == pt.end() ? 0.0 : it->second;
    if (outside) {
      EXPECT_EQ(t, 0.0) << c[0] << "," << c[1] << "," << c[2];
      ++zeroChecked;
    }
    if (inside) {
      EXPECT_EQ(t, occ) << c[0] << "," << c[1] << "," << c[2];
      ++opaqueChecked;
    }
  }
  EXPECT_GT(zeroChecked, 200);
  EXPECT_GT(opaqueChecked, 20);
  const double mo = totalMass(ho), mt = totalMass(ht), mc = totalMass(hc);
  EXPECT_NEAR(mt / mo, frac, 0.01) << mt << " / " << mo;
  EXPECT_NEAR(mc / mo, frac, 0.01) << mc << " / " << mo;
  // Coverage mode puts mass over the transparent part (Pocc ~ 0.125..0.375 of opaque there).
  double covOutside = 0;
  for (auto& [c, occ] : poccMap(hc)) {
    auto ctr = voxelCentre(c, p.origin, r);
    if (ctr[0] + reach < L / 2 - ramp) covOutside += occ;
  }
  EXPECT_GT(covOutside, 0.1 * mc);
}

// Two crossed quads sharing one mask (a vertical stripe u in [1/4, 3/4], the ez-tree leaf pairs): the texture
// test must match the independent oracle of the cropped opaque quads (same rays, so identical away from the
// stripe's edges), while coverage mode (c = 1/2, independent faces) misplaces the occlusion.
TEST(VoxelAlpha, CrossedQuadsWithOneMaskMatchCroppedGeometry) {
  TempDir dir;
  const std::string png = dir / "stripe.png";
  writeRgba(png, 64, 64, [](int x, int) { return x >= 16 && x < 48 ? 1.f : 0.f; }, green);
  const double S = 8;
  Mesh tex, cropped;
  tex.materials = {leafMaterial(png)};
  // A: plane y = 4, u = x / 8, v = z / 8; B: plane x = 4, u = y / 8, v = z / 8. They cross on x = y = 4.
  addQuad(tex, {0, 4, 0}, {S, 4, 0}, {S, 4, S}, {0, 4, S}, {0, 0}, {1, 0}, {1, 1}, {0, 1}, 0);
  addQuad(tex, {4, 0, 0}, {4, S, 0}, {4, S, S}, {4, 0, S}, {0, 0}, {1, 0}, {1, 1}, {0, 1}, 0);
  addQuad(cropped, {2, 4, 0}, {6, 4, 0}, {6, 4, S}, {2, 4, S}, {0, 0}, {1, 0}, {1, 1}, {0, 1}, -1);
  addQuad(cropped, {4, 2, 0}, {4, 6, 0}, {4, 6, S}, {4, 2, S}, {0, 0}, {1, 0}, {1, 1}, {0, 1}, -1);
  FaceData half;
  half.name = "coverage";
  half.components = 1;
  half.values = {0.5f, 0.5f, 0.5f, 0.5f};
  VoxelizeParams p;
  p.voxelSize = 0.5;
  p.rays = 128;
  p.sampling = Sampling::Sobol;
  const VoxelHits ht = voxelizeMesh(tex, true, p), ho = voxelizeMesh(cropped, false, p), hc = voxelizeMesh(tex, false, p, &half);
  const double mt = totalMass(ht), mo = totalMass(ho), mc = totalMass(hc);
  EXPECT_NEAR(mt / mo, 1.0, 0.01) << mt << " vs oracle " << mo;
  auto rms = [](const VoxelHits& a, const VoxelHits& b) {
    auto pa = poccMap(a), pb = poccMap(b);
    for (auto& [c, x] : pb) pa.emplace(c, 0.0);
    double s = 0;
    for (auto& [c, x] : pa) {
      auto it = pb.find(c);
      double d = x - (it == pb.end() ? 0.0 : it->second);
      s += d * d;
    }
    return std::sqrt(s / double(pa.size()));
  };
  const double et = rms(ht, ho), ec = rms(hc, ho);
  EXPECT_LT(et, 0.2 * ec) << "texture rms " << et << ", coverage rms " << ec << " (masses " << mt << ", " << mc << ")";
}

// Material rules of the renderer: the map's alpha times the opacity is the stop probability of the same random
// number as coverage mode (so alpha 1 x opacity 0.5 gives exactly coverage 0.5's records); a MASK material stops
// iff alpha x opacity >= cutoff.
TEST(VoxelAlpha, OpacityAndMaskCutoffRules) {
  TempDir dir;
  const std::string one = dir / "one.png", sixty = dir / "sixty.png";
  writeRgba(one, 8, 8, [](int, int) { return 1.f; }, green);
  writeRgba(sixty, 8, 8, [](int, int) { return 153.f / 255.f; }, green);  // alpha 0.6
  VoxelizeParams p;
  p.voxelSize = 0.5;
  p.rays = 64;
  auto square = [&](const Material& mt) {
    Mesh m;
    m.materials = {mt};
    addSquare(m, 4, 1.1, 0);
    return m;
  };
  Mesh ref;
  addSquare(ref, 4, 1.1, -1);
  FaceData half;
  half.name = "coverage";
  half.components = 1;
  half.values = {0.5f, 0.5f};
  const VoxelHits opaque = voxelizeMesh(ref, false, p), halfCov = voxelizeMesh(ref, false, p, &half);
  ASSERT_GT(opaque.voxelCount(), 0u);
  EXPECT_TRUE(sameRecord(voxelizeMesh(square(leafMaterial(one, 0.5f)), true, p), halfCov));
  EXPECT_TRUE(sameRecord(voxelizeMesh(square(leafMaterial(sixty, 1.f, 0.5f)), true, p), opaque));  // 0.6 >= 0.5
  EXPECT_EQ(voxelizeMesh(square(leafMaterial(sixty, 1.f, 0.7f)), true, p).voxelCount(), 0u);      // 0.6 < 0.7
  EXPECT_EQ(voxelizeMesh(square(leafMaterial(sixty, 0.5f, 0.5f)), true, p).voxelCount(), 0u);     // 0.3 < 0.5
  // Faces without an alpha map keep their coverage in texture mode: identical to coverage mode.
  Material plain;
  plain.name = "plain";
  Mesh pm = square(plain);
  EXPECT_TRUE(sameRecord(voxelizeMesh(pm, true, p, &half), voxelizeMesh(pm, false, p, &half)));
}

// Same bytes for any thread count (the alpha decision is a pure function of (voxel, ray, face) and the map).
TEST(VoxelAlpha, DeterministicForThreadCounts) {
  TempDir dir;
  const std::string png = dir / "disc.png";
  writeRgba(png, 32, 32, [](int x, int y) { return std::hypot(x - 15.5, y - 15.5) < 12 ? 0.8f : 0.f; }, green);
  Mesh m;
  m.materials = {leafMaterial(png)};
  for (int i = 0; i < 40; ++i) {  // a deterministic clump of tilted leaves
    const double a = 0.7 * i, x = 3 * std::cos(a), y = 0.15 * i, zc = 3 * std::sin(a);
    addQuad(m, {x, y, zc}, {x + 1, y + 0.3, zc}, {x + 1, y + 0.8, zc + 1}, {x, y + 0.5, zc + 1}, {0, 0}, {1, 0}, {1, 1},
            {0, 1}, 0);
  }
  VoxelizeParams p;
  p.voxelSize = 0.125;
  p.rays = 32;
  p.sampling = Sampling::Sobol;
  std::vector<VoxelHits> runs;
  for (int threads : {1, 2, 4}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    runs.push_back(voxelizeMesh(m, true, p));
  }
  ASSERT_GT(runs[0].voxelCount(), 3000u);  // several 256-voxel chunks
  EXPECT_TRUE(sameRecord(runs[0], runs[1]));
  EXPECT_TRUE(sameRecord(runs[0], runs[2]));
  p.trace = TraceMode::OccludedThenIntersect;  // the attribute_hits path: same alpha decisions
  p.attributeHits = 0;
  EXPECT_TRUE(sameRecord(voxelizeMesh(m, true, p), runs[0]));
}

// The alpha hash covers the alpha channel only.
TEST(VoxelAlpha, AlphaChannelHashIgnoresColour) {
  TempDir dir;
  const std::string png = dir / "leaf.png";
  auto mask = [](int x, int y) { return (x + y) % 3 == 0 ? 1.f : 0.f; };
  writeRgba(png, 16, 16, mask, green);
  const Hash128 h0 = alpha::alphaChannelHash(png);
  writeRgba(png, 16, 16, mask, [](int x, int) { return std::array<float, 3>{0.9f, 0.1f * (x % 5), 0.3f}; });
  EXPECT_EQ(alpha::alphaChannelHash(png), h0);
  writeRgba(png, 16, 16, [](int x, int y) { return (x + y) % 3 == 1 ? 1.f : 0.f; }, green);
  EXPECT_FALSE(alpha::alphaChannelHash(png) == h0);
  EXPECT_THROW(alpha::alphaChannelHash(dir / "missing.png"), InputError);
}

// Issue #7 through the engine: ReadMesh -> BakeAttributes -> ApplyCoverage -> Voxelize(alpha = texture) on an
// OBJ whose leaf material uses one RGBA PNG as colour and alpha map. Editing only its RGB re-bakes but keeps
// Voxelize cached (no ray casting); editing its alpha re-runs Voxelize, naming the alpha channel as the reason,
// and the texture-mode record differs from before.
TEST(VoxelAlpha, ColourEditKeepsVoxelizeCachedAlphaEditRerunsIt) {
  TempDir dir;
  const std::string png = dir / "asset/leaf.png";
  fs::create_directories(dir / "asset");
  auto stripe = [](int x, int) { return x >= 4 && x < 12 ? 1.f : 0.f; };
  writeRgba(png, 16, 16, stripe, green);
  test::spit(dir / "asset/leaf.mtl", "newmtl leaf\nKd 1 1 1\nmap_Kd leaf.png\nmap_d leaf.png\n");
  test::spit(dir / "asset/leaf.obj",
             "mtllib leaf.mtl\nv 0 0 0\nv 4 0 0\nv 4 4 0\nv 0 4 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl leaf\n"
             "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n");
  const std::string graph = R"({"version": 1, "nodes": {
    "read": {"type": "ReadMesh", "params": {"path": ")" + (dir / "asset/leaf.obj") + R"("}},
    "bake": {"type": "BakeAttributes", "inputs": {"mesh": "read.mesh"}},
    "geometry": {"type": "ApplyCoverage", "inputs": {"mesh": "read.mesh", "coverage": "bake.coverage"}},
    "voxelize": {"type": "Voxelize", "params": {"voxel_size": 0.5, "rays": 32, "alpha": "texture"}, "inputs": {"mesh": "geometry.mesh"}},
    "covmode": {"type": "Voxelize", "params": {"voxel_size": 0.5, "rays": 32}, "inputs": {"mesh": "geometry.mesh"}}}})";
  auto run = [&](std::shared_ptr<const VoxelHits>* hits = nullptr) {
    Graph g = parseGraph(graph, dir / "g.graph.json", {});
    RunOptions o;
    o.cacheDir = dir / "cache";
    Engine e(g, o);
    RunReport r = e.run();
    if (hits) *hits = e.output("voxelize", "hits").as<VoxelHits>();
    return r;
  };
  std::shared_ptr<const VoxelHits> h0, h2;
  RunReport r0 = run(&h0);
  EXPECT_EQ(r0.find("voxelize")->status, "computed");
  ASSERT_GT(h0->voxelCount(), 0u);

  writeRgba(png, 16, 16, stripe, [](int x, int y) { return std::array<float, 3>{0.9f, 0.05f * x, 0.02f * y}; });
  RunReport r1 = run();
  EXPECT_EQ(r1.find("bake")->status, "computed");  // the colour did change
  EXPECT_EQ(r1.find("geometry")->status, "cached");
  EXPECT_EQ(r1.find("voxelize")->status, "cached") << r1.find("voxelize")->reason;
  EXPECT_EQ(r1.find("covmode")->status, "cached");

  // Move the stripe (same mean alpha over the square): Voxelize re-runs because of the alpha channel.
  writeRgba(png, 16, 16, [](int x, int) { return x >= 2 && x < 10 ? 1.f : 0.f; }, green);
  RunReport r2 = run(&h2);
  EXPECT_EQ(r2.find("voxelize")->status, "computed");
  EXPECT_NE(r2.find("voxelize")->reason.find("alpha channel"), std::string::npos) << r2.find("voxelize")->reason;
  EXPECT_FALSE(sameRecord(*h0, *h2));
}
