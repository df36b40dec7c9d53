// Renderer (issue 8; paper Sec. 6.3, Fig. 12): coverage of analytic scenes against closed forms,
// alpha testing, mesh-volume occlusion, SGGX sampling, determinism across thread counts, image
// encoding round trips.
#include <cmath>
#include <cstring>

#include <OpenImageIO/imageio.h>
#include <tbb/global_control.h>

#include "lodgraph/lodgraph.hpp"
#include "render/render_core.hpp"
#include "render/render_io.hpp"
#include "render/sggx.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::render;
using lodgraph::test::TempDir;

namespace {

Interrupter gIntr;

// Adds the quad p0, p0+a, p0+a+b, p0+b (two triangles) with UVs (0,0),(1,0),(1,1),(0,1).
void addQuad(Mesh& m, V3 p0, V3 a, V3 b, Rgb albedo = {0.5f, 0.5f, 0.5f}, float coverage = 1.f, int material = -1) {
  auto P = [&](double s, double t) { return TriMesh::Point(p0[0] + s * a[0] + t * b[0], p0[1] + s * a[1] + t * b[1], p0[2] + s * a[2] + t * b[2]); };
  auto v0 = m.editOm().add_vertex(P(0, 0)), v1 = m.editOm().add_vertex(P(1, 0)), v2 = m.editOm().add_vertex(P(1, 1)), v3 = m.editOm().add_vertex(P(0, 1));
  const OpenMesh::Vec2f uv[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  const TriMesh::VertexHandle vs[4] = {v0, v1, v2, v3};
  for (auto tri : {std::array<int, 3>{0, 1, 2}, std::array<int, 3>{0, 2, 3}}) {
    auto f = m.addTriangle(vs[tri[0]], vs[tri[1]], vs[tri[2]]);
    ASSERT_TRUE(f.is_valid());
    m.albedo[f] = albedo;
    m.coverage[f] = coverage;
    m.material[f] = material;
    for (auto h : m.om().fh_range(f)) {
      auto vh = m.om().to_vertex_handle(h);
      for (int k = 0; k < 4; ++k)
        if (vh == vs[k]) m.editOm().set_texcoord2D(h, uv[k]);
    }
  }
}

// A box of n³ voxels of size h starting at the world origin (voxel i covers [i h, (i+1) h)),
// constant density rho and SGGX S (Mitsuba order), albedo a.
std::shared_ptr<Volume> boxVolume(int n, double h, float rho, S6 S = {1, 1, 1, 0, 0, 0}, openvdb::Vec3s a = openvdb::Vec3s(0.8f),
                                  openvdb::Vec3d origin = openvdb::Vec3d(0.0), std::array<int, 3> dims = {0, 0, 0}) {
  if (dims[0] == 0) dims = {n, n, n};
  ensureOpenVdbInitialized();
  auto xf = openvdb::math::Transform::createLinearTransform(h);
  xf->postTranslate(origin + openvdb::Vec3d(0.5 * h));
  auto d = openvdb::FloatGrid::create(0.f);
  auto g = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto o = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto al = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  for (int i = 0; i < dims[0]; ++i)
    for (int j = 0; j < dims[1]; ++j)
      for (int k = 0; k < dims[2]; ++k) {
        openvdb::Coord c(i, j, k);
        d->tree().setValue(c, rho);
        g->tree().setValue(c, openvdb::Vec3s(S[0], S[1], S[2]));
        o->tree().setValue(c, openvdb::Vec3s(S[3], S[4], S[5]));
        al->tree().setValue(c, a);
      }
  auto v = std::make_shared<Volume>();
  auto add = [&](openvdb::GridBase::Ptr gr, const char* name) {
    gr->setName(name);
    gr->setTransform(xf->copy());
    v->grids.push_back(gr);
  };
  add(d, "density");
  add(g, "sggx_diag");
  add(o, "sggx_offdiag");
  add(al, "albedo");
  v->metadata["color_space"] = "lin_rec709";
  return v;
}

// Pixel rectangle of (x, y) in the camera plane coordinates (right, up) relative to the world origin.
struct Rect {
  double r0, r1, u0, u1;
};
Rect pixelRect(const Camera& c, int x, int y) {
  const double cr = c.center[0] * c.right[0] + c.center[1] * c.right[1] + c.center[2] * c.right[2];
  const double cu = c.center[0] * c.up[0] + c.center[1] * c.up[1] + c.center[2] * c.up[2];
  return {cr + (x - 0.5 * c.width) * c.pixelSize, cr + (x + 1 - 0.5 * c.width) * c.pixelSize,
          cu + (0.5 * c.height - y - 1) * c.pixelSize, cu + (0.5 * c.height - y) * c.pixelSize};
}
bool inside(const Rect& p, double r0, double r1, double u0, double u1) {
  return p.r0 >= r0 && p.r1 <= r1 && p.u0 >= u0 && p.u1 <= u1;
}
bool outside(const Rect& p, double r0, double r1, double u0, double u1) {
  return p.r1 <= r0 || p.r0 >= r1 || p.u1 <= u0 || p.u0 >= u1;
}

// The camera looking along `dir` among the axes views.
Camera axisCamera(const V3& lo, const V3& hi, V3 dir, double ps) {
  CameraOptions co;
  co.views = Views::Axes;
  co.pixelSize = ps;
  for (const Camera& c : makeCameras(lo, hi, co))
    if (c.dir == dir) return c;
  ADD_FAILURE() << "no such axis camera";
  return {};
}

double sum(const Image& im) {
  double s = 0;
  for (float v : im.pixels) s += v;
  return s;
}

RenderOptions coverageOnly(int spp = 16) {
  RenderOptions o;
  o.spp = spp;
  o.shading = false;
  return o;
}

}  // namespace

TEST(RenderCameras, OrbitFramesTheBoxWithTenViewsAndIdenticalCamerasForIdenticalBoxes) {
  CameraOptions co;
  co.imageSize = 128;
  auto a = makeCameras({0, 0, 0}, {1, 2, 1}, co);
  auto b = makeCameras({0, 0, 0}, {1, 2, 1}, co);
  ASSERT_EQ(a.size(), 10u);
  EXPECT_EQ(a, b);
  int maxSide = 0;
  for (const Camera& c : a) {
    maxSide = std::max({maxSide, c.width, c.height});
    // Orthonormal frame.
    auto d = [](const V3& x, const V3& y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    EXPECT_NEAR(d(c.dir, c.dir), 1, 1e-12);
    EXPECT_NEAR(d(c.right, c.dir), 0, 1e-12);
    EXPECT_NEAR(d(c.up, c.dir), 0, 1e-12);
    EXPECT_NEAR(d(c.up, c.right), 0, 1e-12);
  }
  EXPECT_EQ(maxSide, 128);
  // Horizontal views (first 8) have no vertical component; the last 2 look down at 60 degrees.
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(a[i].dir[1], 0, 1e-12);
  for (int i = 8; i < 10; ++i) EXPECT_NEAR(a[i].dir[1], -std::sin(M_PI / 3), 1e-12);
  // Too fine a pixel size is refused naming the param.
  co.pixelSize = 1e-6;
  try {
    makeCameras({0, 0, 0}, {1, 1, 1}, co);
    FAIL();
  } catch (const ParamError& e) {
    EXPECT_EQ(e.where(), "params/pixel_size");
  }
}

TEST(RenderCoverage, OpaqueSquareCoversItsAreaWithinThePixelQuantizationBound) {
  const double s = 1.3, ps = 0.047;
  Mesh m;
  addQuad(m, {0.1, 0.2, 0}, {s, 0, 0}, {0, s, 0});
  for (int spp : {1, 16}) {
    Camera c = axisCamera({0, 0, -1}, {1.5, 1.6, 1}, {0, 0, -1}, ps);
    auto R = renderScene(&m, nullptr, {c}, coverageOnly(spp), gIntr);
    const int n = int(std::lround(std::sqrt(double(spp))));
    const double area = sum(R.coverage[0]) * ps * ps;
    // Each of the 4 edges crosses ~s/ps pixel columns; per column the straddling stratum row errs by
    // at most 1/n of a pixel: |area - s²| <= perimeter · ps / n.
    EXPECT_NEAR(area, s * s, 4 * s * ps / n) << "spp " << spp;
    int interior = 0;
    for (int y = 0; y < c.height; ++y)
      for (int x = 0; x < c.width; ++x) {
        Rect p = pixelRect(c, x, y);
        const float a = R.coverage[0].pixels[size_t(y) * c.width + x];
        if (inside(p, 0.1, 0.1 + s, 0.2, 0.2 + s)) {
          EXPECT_EQ(a, 1.f);
          ++interior;
        }
        if (outside(p, 0.1, 0.1 + s, 0.2, 0.2 + s)) EXPECT_EQ(a, 0.f);
      }
    EXPECT_GT(interior, 500);
  }
}

TEST(RenderCoverage, HomogeneousVolumeBoxMatchesBeerLambert) {
  const int n = 8;
  const double h = 0.1, L = n * h;
  for (float rho : {0.5f, 3.f}) {
    auto vol = boxVolume(n, h, rho);
    for (V3 dir : {V3{0, 0, -1}, V3{1, 0, 0}, V3{0, -1, 0}}) {
      Camera c = axisCamera({0, 0, 0}, {L, L, L}, dir, 0.033);
      auto R = renderScene(nullptr, vol.get(), {c}, coverageOnly(4), gIntr);
      const double expect = 1.0 - std::exp(-double(rho) * L);
      int checked = 0;
      double lo = 0, hi = L;  // the box projects to [0, L]² in (right, up) up to the axes' signs
      for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x) {
          Rect p = pixelRect(c, x, y);
          // Projected box: right/up are ± world axes, so the box spans [-L, 0] or [0, L] per axis.
          auto span = [&](const V3& ax) {
            double a = 0, b = 0;
            for (int k = 0; k < 3; ++k) {
              a += std::min(0.0, ax[k] * L);
              b += std::max(0.0, ax[k] * L);
            }
            return std::pair<double, double>(a, b);
          };
          auto [r0, r1] = span(c.right);
          auto [u0, u1] = span(c.up);
          const float a = R.coverage[0].pixels[size_t(y) * c.width + x];
          if (inside(p, r0, r1, u0, u1)) {
            EXPECT_NEAR(a, expect, 1e-3);
            ++checked;
          }
          if (outside(p, r0, r1, u0, u1)) EXPECT_EQ(a, 0.f);
        }
      (void)lo;
      (void)hi;
      EXPECT_GT(checked, 400);
    }
  }
}

TEST(RenderCoverage, FlatSggxSlabHasSigmaEqualToAbsCos) {
  // S = n nᵀ with n tilted by θ from the view axis z: σ(z) = |cos θ| → α = 1 − exp(−ρ L |cos θ|).
  const int n = 6;
  const double h = 0.1, L = n * h;
  const float rho = 4.f;
  for (double deg : {0.0, 30.0, 60.0, 90.0}) {
    const double th = deg * M_PI / 180.0;
    const double nx = std::sin(th), nz = std::cos(th);
    S6 S{nx * nx, 0, nz * nz, 0, nx * nz, 0};
    auto vol = boxVolume(n, h, rho, S);
    Camera c = axisCamera({0, 0, 0}, {L, L, L}, {0, 0, -1}, 0.05);
    auto R = renderScene(nullptr, vol.get(), {c}, coverageOnly(1), gIntr);
    const double expect = 1.0 - std::exp(-rho * L * std::abs(nz));
    int checked = 0;
    for (int y = 0; y < c.height; ++y)
      for (int x = 0; x < c.width; ++x)
        if (inside(pixelRect(c, x, y), 0, L, 0, L)) {
          EXPECT_NEAR(R.coverage[0].pixels[size_t(y) * c.width + x], expect, 1e-3) << deg << " deg";
          ++checked;
        }
    EXPECT_GT(checked, 50);
    // Seen along y (⊥ n for any θ): σ = 0, fully transparent.
    Camera cy = axisCamera({0, 0, 0}, {L, L, L}, {0, -1, 0}, 0.05);
    auto Ry = renderScene(nullptr, vol.get(), {cy}, coverageOnly(1), gIntr);
    EXPECT_NEAR(sum(Ry.coverage[0]), 0.0, 1e-9);
  }
}

TEST(RenderCoverage, ObliqueViewThroughAFlatSlabUsesTheFullSggxMatrix) {
  // Slab [0,3]×[0,0.6]×[0,0.4] of flat flakes n = (sin θ, 0, cos θ), seen along ω = (sin φ, 0, −cos φ):
  // rays crossing top and bottom faces travel Lz / cos φ with σ = |ω·n| = |cos(θ + φ)|.
  const double h = 0.1, Lz = 0.4, phi = 30.0 * M_PI / 180.0;
  const float rho = 3.f;
  Camera c;
  c.dir = {std::sin(phi), 0, -std::cos(phi)};
  c.up = {0, 1, 0};
  c.right = {std::cos(phi), 0, std::sin(phi)};  // right = dir × up
  c.center = {1.5, 0.3, 0.2};
  c.pixelSize = 0.05;
  c.width = 80;
  c.height = 20;
  for (double deg : {0.0, 40.0, -50.0, 1000.0}) {  // 1000: isotropic S = I
    const bool iso = deg > 360;
    const double th = deg * M_PI / 180.0;
    const double nx = std::sin(th), nz = std::cos(th);
    S6 S = iso ? S6{1, 1, 1, 0, 0, 0} : S6{nx * nx, 0, nz * nz, 0, nx * nz, 0};
    auto vol = boxVolume(0, h, rho, S, openvdb::Vec3s(0.8f), openvdb::Vec3d(0.0), {30, 6, 4});
    auto R = renderScene(nullptr, vol.get(), {c}, coverageOnly(1), gIntr);
    const double sigma = iso ? 1.0 : std::abs(std::cos(th + phi));
    const double expect = 1.0 - std::exp(-rho * Lz * sigma / std::cos(phi));
    int checked = 0;
    for (int y = 0; y < c.height; ++y)
      for (int x = 0; x < c.width; ++x) {
        // Pixel centre ray: o + t·dir with o on the plane through the camera centre.
        const double pr = (x + 0.5 - 0.5 * c.width) * c.pixelSize, pu = (0.5 * c.height - y - 0.5) * c.pixelSize;
        V3 o;
        for (int k = 0; k < 3; ++k) o[k] = c.center[k] + c.right[k] * pr + c.up[k] * pu;
        auto xAt = [&](double z) { return o[0] + (z - o[2]) / c.dir[2] * c.dir[0]; };
        if (std::min(xAt(0), xAt(Lz)) > 0.2 && std::max(xAt(0), xAt(Lz)) < 2.8 && o[1] > 0.1 && o[1] < 0.5) {
          EXPECT_NEAR(R.coverage[0].pixels[size_t(y) * c.width + x], expect, 1e-3) << deg << " deg";
          ++checked;
        }
      }
    EXPECT_GT(checked, 200);
  }
}

TEST(RenderCoverage, AlphaTestedQuadCoversTheTexturesOpaqueFraction) {
  TempDir t;
  // 64×64 RGBA texture: stripes of 8 columns, 3 of the 8 opaque (fraction 3/8).
  const int W = 64;
  std::vector<unsigned char> px(W * W * 4);
  for (int y = 0; y < W; ++y)
    for (int x = 0; x < W; ++x) {
      const int stripe = x / 8;
      const bool opaque = stripe == 0 || stripe == 3 || stripe == 5;
      unsigned char* p = &px[(y * W + x) * 4];
      p[0] = 200; p[1] = 100; p[2] = 50; p[3] = opaque ? 255 : 0;
    }
  const std::string tex = t / "stripes.png";
  {
    auto out = OIIO::ImageOutput::create(tex);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(W, W, 4, OIIO::TypeDesc::UINT8);
    ASSERT_TRUE(out->open(tex, spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  const double ps = 1.0 / 47.0;
  for (float cutoff : {0.5f, -1.f}) {
    Mesh m;
    Material mt;
    mt.name = "stripes";
    mt.diffuseMap.path = tex;
    mt.alphaMap.path = tex;
    mt.alphaCutoff = cutoff;
    m.materials.push_back(mt);
    addQuad(m, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}, 1.f, 0);
    Camera c = axisCamera({0, 0, -0.1}, {1, 1, 0.1}, {0, 0, -1}, ps);
    auto R = renderScene(&m, nullptr, {c}, coverageOnly(64), gIntr);
    const double frac = sum(R.coverage[0]) * ps * ps;
    // Perimeter of the opaque stripes: 3 × (2 · 1 + 2 · 1/8); bound perimeter · ps / n (n = 8);
    // the stochastic (blended) case adds binomial noise of ~1e-3.
    const double bound = 3 * 2.25 * ps / 8 + (cutoff < 0 ? 0.006 : 0.0);
    EXPECT_NEAR(frac, 3.0 / 8.0, bound) << "cutoff " << cutoff;
    // The faces mode ignores the texture and uses the per-face coverage.
    RenderOptions fo = coverageOnly(64);
    fo.alpha = AlphaSource::Faces;
    auto F = renderScene(&m, nullptr, {c}, fo, gIntr);
    EXPECT_NEAR(sum(F.coverage[0]) * ps * ps, 1.0, 4 * ps / 8);
  }
  // Stochastic per-face coverage 0.4 without texture.
  Mesh q;
  addQuad(q, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}, 0.4f);
  Camera c = axisCamera({0, 0, -0.1}, {1, 1, 0.1}, {0, 0, -1}, ps);
  RenderOptions fo = coverageOnly(64);
  fo.alpha = AlphaSource::Faces;
  auto F = renderScene(&q, nullptr, {c}, fo, gIntr);
  EXPECT_NEAR(sum(F.coverage[0]) * ps * ps, 0.4, 0.01);
  // A missing alpha texture is an input error naming the file.
  Mesh bad;
  Material mt;
  mt.name = "gone";
  mt.alphaMap.path = t / "missing.png";
  bad.materials.push_back(mt);
  addQuad(bad, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}, 1.f, 0);
  try {
    renderScene(&bad, nullptr, {c}, coverageOnly(1), gIntr);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.located().find("missing.png"), std::string::npos);
  }
}

TEST(RenderShading, MeshOccludesTheVolumeAndShowsItsOwnColour) {
  const int n = 8;
  const double h = 0.1, L = n * h;
  const float rho = 3.f;
  auto vol = boxVolume(n, h, rho, {1, 1, 1, 0, 0, 0}, openvdb::Vec3s(0.9f, 0.1f, 0.1f));
  const Rgb albedo{0.5f, 0.3f, 0.2f};
  Mesh m;
  addQuad(m, {0.2, 0.2, 1.0}, {0.4, 0, 0}, {0, 0.4, 0}, albedo);  // in front of the box (camera at +z)
  Camera c = axisCamera({0, 0, 0}, {L, L, 1.0}, {0, 0, -1}, 0.03);
  RenderOptions o;
  o.spp = 4;
  o.sunDirection = {0, 0, 1};  // from the camera side: the quad is lit without shadow
  o.sunIrradiance = 2.0;
  o.skyRadiance = 0.3;
  auto R = renderScene(&m, vol.get(), {c}, o, gIntr);
  auto Q = renderScene(&m, nullptr, {c}, o, gIntr);
  int quadPx = 0, volPx = 0;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const size_t i = size_t(y) * c.width + x;
      Rect p = pixelRect(c, x, y);
      if (inside(p, 0.2, 0.6, 0.2, 0.6)) {
        ++quadPx;
        EXPECT_EQ(R.coverage[0].pixels[i], 1.f);
        for (int k = 0; k < 3; ++k) {
          const double expect = albedo[k] * (o.sunIrradiance / M_PI + o.skyRadiance);
          EXPECT_NEAR(R.shaded[0].pixels[i * 4 + k], expect, 1e-5);
          EXPECT_EQ(R.shaded[0].pixels[i * 4 + k], Q.shaded[0].pixels[i * 4 + k]);  // the volume adds nothing
        }
      } else if (inside(p, 0, L, 0, L) && outside(p, 0.2, 0.6, 0.2, 0.6)) {
        ++volPx;
        EXPECT_NEAR(R.coverage[0].pixels[i], 1.0 - std::exp(-rho * L), 1e-3);
      }
    }
  EXPECT_GT(quadPx, 100);
  EXPECT_GT(volPx, 100);
}

TEST(RenderShading, SkyOnlyShadingIsAlbedoTimesSkyTimesCoverage) {
  // Without sun, the sky term is exact: volume C = a·L·α (diffuse SGGX phase integrates to 1),
  // opaque surface C = a·L.
  const int n = 5;
  const double h = 0.1, L = n * h;
  const openvdb::Vec3s a(0.7f, 0.4f, 0.2f);
  auto vol = boxVolume(n, h, 2.f, {0.2, 1.0, 0.5, 0.1, 0.0, -0.2}, a);
  Mesh m;
  addQuad(m, {0.1, 0.1, 0.7}, {0.1, 0, 0}, {0, 0.1, 0}, {0.25f, 0.5f, 0.75f});
  RenderOptions o;
  o.spp = 4;
  o.sunIrradiance = 0;
  o.skyRadiance = 0.6;
  CameraOptions co;
  co.imageSize = 48;
  auto cams = makeCameras({0, 0, 0}, {L, L, 0.8}, co);
  auto R = renderScene(&m, vol.get(), cams, o, gIntr);
  for (size_t ci = 0; ci < cams.size(); ++ci) {
    const Image& S = R.shaded[ci];
    for (size_t i = 0; i < size_t(S.width) * S.height; ++i) {
      const float al = S.pixels[i * 4 + 3];
      EXPECT_EQ(al, R.coverage[ci].pixels[i]);
      if (al == 0.f) {
        for (int k = 0; k < 3; ++k) EXPECT_EQ(S.pixels[i * 4 + k], 0.f);
        continue;
      }
      // Mixed pixels blend the two closed forms; check the bounds, and exactness where only the volume is seen.
      for (int k = 0; k < 3; ++k) {
        const double lo = std::min(a[k], std::array<float, 3>{0.25f, 0.5f, 0.75f}[k]) * o.skyRadiance * al;
        const double hi = std::max(a[k], std::array<float, 3>{0.25f, 0.5f, 0.75f}[k]) * o.skyRadiance * al;
        EXPECT_GE(S.pixels[i * 4 + k], lo - 1e-5);
        EXPECT_LE(S.pixels[i * 4 + k], hi + 1e-5);
      }
    }
  }
  auto V = renderScene(nullptr, vol.get(), cams, o, gIntr);
  for (size_t ci = 0; ci < cams.size(); ++ci)
    for (size_t i = 0; i < V.coverage[ci].pixels.size(); ++i)
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(V.shaded[ci].pixels[i * 4 + k], a[k] * o.skyRadiance * V.coverage[ci].pixels[i], 1e-5);
}

TEST(RenderSggx, VisibleNormalSamplingMatchesQuadratureOfTheDistribution) {
  // An anisotropic S (eigenvalues ~ 1, 0.3, 0.05, rotated): D is normalised so that
  // ∫ <ω, m>₊ D(m) dm = σ(ω), and the visible normals from ω have density <ω, m>₊ D(m) / σ(ω).
  const S6 S{0.6, 0.45, 0.3, 0.25, -0.1, 0.12};
  const double wi[3] = {0.48, -0.6, 0.64};
  const int NT = 600, NP = 1200;
  double proj = 0, meanCos = 0, meanM[3] = {0, 0, 0};
  for (int i = 0; i < NT; ++i) {
    const double th = (i + 0.5) * M_PI / NT;
    for (int j = 0; j < NP; ++j) {
      const double ph = (j + 0.5) * 2 * M_PI / NP;
      const double m[3] = {std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)};
      const double dA = std::sin(th) * (M_PI / NT) * (2 * M_PI / NP);
      const double c = std::max(0.0, wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2]);
      const double w = c * sggxD(S, m) * dA;
      proj += w;
      meanCos += w * c;
      for (int k = 0; k < 3; ++k) meanM[k] += w * m[k];
    }
  }
  const double sig = sggxSigma(S, wi);
  EXPECT_NEAR(proj, sig, 2e-3 * sig);
  double mc = 0, mm[3] = {0, 0, 0};
  const int N = 200000;
  for (int s = 0; s < N; ++s) {
    double m[3];
    sggxSampleVisibleNormal(S, wi, (s + 0.5) / N, std::fmod(s * 0.6180339887498949, 1.0), m);
    EXPECT_NEAR(m[0] * m[0] + m[1] * m[1] + m[2] * m[2], 1.0, 1e-9);
    mc += wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2];
    for (int k = 0; k < 3; ++k) mm[k] += m[k];
  }
  EXPECT_NEAR(mc / N, meanCos / proj, 3e-3);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(mm[k] / N, meanM[k] / proj, 3e-3) << k;
}

TEST(RenderDeterminism, SameBytesForOneAndTwoThreads) {
  TempDir t;
  // Alpha-textured blended quads, a partially covered quad and an SGGX volume, with shading.
  const int W = 16;
  std::vector<unsigned char> px(W * W * 4);
  for (int i = 0; i < W * W; ++i) {
    px[i * 4] = 180; px[i * 4 + 1] = 90; px[i * 4 + 2] = 40;
    px[i * 4 + 3] = (unsigned char)((i * 37) % 256);
  }
  const std::string tex = t / "noise.png";
  {
    auto out = OIIO::ImageOutput::create(tex);
    OIIO::ImageSpec spec(W, W, 4, OIIO::TypeDesc::UINT8);
    ASSERT_TRUE(out && out->open(tex, spec) && out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  Mesh m;
  Material mt;
  mt.name = "leaf";
  mt.alphaMap.path = tex;
  m.materials.push_back(mt);
  for (int i = 0; i < 6; ++i)
    addQuad(m, {0.1 * i, 0.05 * i, 0.15 * i}, {0.3, 0.1, 0}, {0, 0.3, 0.2}, {0.3f, 0.6f, 0.2f}, 1.f, i % 2 ? 0 : -1);
  addQuad(m, {0, 0, 0.9}, {0.8, 0, 0}, {0, 0.8, 0}, {0.8f, 0.8f, 0.8f}, 0.5f);
  for (auto f : m.om().faces()) m.specular[f] = {0.04f, 0.04f, 0.04f};
  auto vol = boxVolume(6, 0.12, 2.5f, {0.3, 1.0, 0.6, 0.2, 0.1, -0.1});
  CameraOptions co;
  co.imageSize = 40;
  auto cams = makeCameras({0, 0, 0}, {1, 1, 1}, co);
  RenderOptions o;
  o.spp = 4;
  o.seed = 7;
  std::string bytes[2];
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    auto R = renderScene(&m, vol.get(), cams, o, gIntr);
    ByteWriter w;
    serializeRenderImages(R, w);
    bytes[threads - 1] = w.bytes();
    // Non-trivial content: coverage strictly between 0 and 1 somewhere, colour somewhere.
    double s = 0;
    for (auto& im : R.shaded) s += sum(im);
    EXPECT_GT(s, 1.0);
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  // Different seeds change the stochastic parts.
  o.seed = 8;
  auto R8 = renderScene(&m, vol.get(), cams, o, gIntr);
  ByteWriter w8;
  serializeRenderImages(R8, w8);
  EXPECT_NE(w8.bytes(), bytes[0]);
  // Round trip of the value type.
  ByteReader rd(bytes[0]);
  auto back = deserializeRenderImages(rd);
  ByteWriter w2;
  serializeRenderImages(*back, w2);
  EXPECT_EQ(w2.bytes(), bytes[0]);
  // Truncated data is refused.
  ByteReader bad(std::string_view(bytes[0]).substr(0, bytes[0].size() / 2));
  EXPECT_ANY_THROW(deserializeRenderImages(bad));
}

TEST(RenderFiles, ExrRoundTripsExactlyAndPngUsesTheSrgbOetf) {
  Image im;
  im.width = 3;
  im.height = 2;
  im.channels = 4;
  im.channelNames = {"R", "G", "B", "A"};
  im.colorSpace = "lin_rec709";
  im.pixels = {0.5f, 0.25f, 0.125f, 1.f, 0.f, 0.f, 0.f, 0.f, 0.2f, 0.1f, 0.f, 0.5f,
               1.f, 1.f, 1.f, 1.f, 0.03f, 0.3f, 3.f, 1.f, 0.1f, 0.1f, 0.1f, 0.25f};
  const std::string exr = encodeExr(im);
  EXPECT_EQ(exr, encodeExr(im));
  Image back = decodeImage(exr, "exr");
  ASSERT_EQ(back.channels, 4);
  EXPECT_EQ(back.pixels, im.pixels);
  DisplayOptions d;
  d.background = {0.f, 0.f, 0.f};
  Image png = decodeImage(encodeDisplayPng(im, d), "png");
  ASSERT_EQ(png.channels, 3);
  auto srgb = [](double v) {
    v = std::clamp(v, 0.0, 1.0);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
  };
  for (int i = 0; i < 6; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(png.pixels[i * 3 + c], srgb(im.pixels[i * 4 + c]), 0.5 / 255 + 1e-6);
  // White background under the transparent pixel.
  d.background = {1.f, 1.f, 1.f};
  Image pw = decodeImage(encodeDisplayPng(im, d), "png");
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(pw.pixels[3 + c], 1.0, 1e-6);
}

TEST(RenderFiles, PngThroughTheOcioDisplayTransform) {
  LODGRAPH_REQUIRE_SHARED("ocio");
  const std::string cfgPath = lodgraph::test::sharedDir() + "/ocio/cg-config-v1.0.0_aces-v1.3_ocio-v2.1.ocio";
  Image im;
  im.width = 4;
  im.height = 1;
  im.channels = 4;
  im.channelNames = {"R", "G", "B", "A"};
  im.colorSpace = "lin_rec709";  // an alias in the ACES cg config
  im.pixels = {0.5f, 0.25f, 0.125f, 1.f, 0.02f, 0.3f, 0.9f, 1.f, 0.18f, 0.18f, 0.18f, 1.f, 0.7f, 0.6f, 0.01f, 1.f};
  DisplayOptions plain;
  Image ref = decodeImage(encodeDisplayPng(im, plain), "png");
  DisplayOptions o;
  o.config = color::loadColorConfig(cfgPath);
  o.display = "sRGB - Display";
  o.view = "Un-tone-mapped";  // linear Rec.709 -> sRGB piecewise curve: the plain OETF within rounding
  Image un = decodeImage(encodeDisplayPng(im, o), "png");
  for (size_t i = 0; i < ref.pixels.size(); ++i) EXPECT_NEAR(un.pixels[i], ref.pixels[i], 1.01 / 255) << i;
  o.view = "";  // default view: ACES 1.0 SDR Video tone mapping, visibly different
  Image aces = decodeImage(encodeDisplayPng(im, o), "png");
  double diff = 0;
  for (size_t i = 0; i < ref.pixels.size(); ++i) diff += std::abs(aces.pixels[i] - ref.pixels[i]);
  EXPECT_GT(diff, 0.05);
  o.view = "no such view";
  EXPECT_THROW(encodeDisplayPng(im, o), ParamError);
  o.view = "";
  im.colorSpace = "no such space";
  EXPECT_THROW(encodeDisplayPng(im, o), InputError);
}
