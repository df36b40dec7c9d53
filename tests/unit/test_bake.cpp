// BakeAttributes: exact texture means against an independent texel integral, alpha coverage,
// roughness/normal-map SGGX, missing textures, determinism.
#include <cmath>
#include <filesystem>
#include <functional>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>
#include <tbb/global_control.h>

#include "bake/bake.hpp"
#include "common/alpha_maps.hpp"
#include "io/ReadMesh.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;

namespace {

void writeImage(const std::string& path, int w, int h, int nch, const std::vector<float>& px,
                OIIO::TypeDesc fmt = OIIO::TypeDesc::FLOAT) {
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out) << path;
  OIIO::ImageSpec spec(w, h, nch, fmt);
  ASSERT_TRUE(out->open(path, spec)) << out->geterror();
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}

// One triangle in the z=0 plane with the given UVs, using material 0.
Mesh triangle(Vec2f a, Vec2f b, Vec2f c, const Material& mat) {
  Mesh m;
  auto v0 = m.editOm().add_vertex(Vec3d(a[0], a[1], 0));
  auto v1 = m.editOm().add_vertex(Vec3d(b[0], b[1], 0));
  auto v2 = m.editOm().add_vertex(Vec3d(c[0], c[1], 0));
  if ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) < 0) std::swap(v1, v2);
  auto f = m.addTriangle(v0, v1, v2);
  for (auto h : m.om().fh_range(f)) {
    auto p = m.om().point(m.om().to_vertex_handle(h));
    m.editOm().set_texcoord2D(h, Vec2f(float(p[0]), float(p[1])));
  }
  m.material[f] = 0;
  m.materials = {mat};
  return m;
}

// Two triangles covering [0,1]^2 (UV = position), material 0: the whole texture once.
Mesh unitSquare(const Material& mat) {
  Mesh m = triangle(Vec2f(0, 0), Vec2f(1, 0), Vec2f(0, 1), mat);
  auto v3 = m.editOm().add_vertex(Vec3d(1, 1, 0));
  auto f2 = m.addTriangle(TriMesh::VertexHandle(1), v3, TriMesh::VertexHandle(2));
  EXPECT_TRUE(f2.is_valid());
  for (auto h : m.om().fh_range(f2)) {
    auto p = m.om().point(m.om().to_vertex_handle(h));
    m.editOm().set_texcoord2D(h, Vec2f(float(p[0]), float(p[1])));
  }
  m.material[f2] = 0;
  return m;
}

// Independent oracle: exact integral of the bilinearly interpolated (level-0, periodic) texture
// over a UV triangle, by clipping the triangle against each bilinear cell (between texel centres)
// and integrating the cell's bilinear polynomial exactly (edge-midpoint rule, exact for degree 2).
double exactMean(const std::vector<float>& tex, int W, int H, int nch, int ch, Vec2f a, Vec2f b, Vec2f c) {
  // Work in texel units of (s, t) = (u, 1 - v), x = s·W − 0.5 so texel centres are integers.
  auto toX = [&](Vec2f p) { return std::array<double, 2>{p[0] * double(W) - 0.5, (1.0 - p[1]) * double(H) - 0.5}; };
  std::vector<std::array<double, 2>> tri = {toX(a), toX(b), toX(c)};
  auto texel = [&](long i, long j) {
    i = ((i % W) + W) % W;
    j = ((j % H) + H) % H;
    return double(tex[(size_t(j) * W + i) * nch + ch]);
  };
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (auto& p : tri) {
    x0 = std::min(x0, p[0]); x1 = std::max(x1, p[0]);
    y0 = std::min(y0, p[1]); y1 = std::max(y1, p[1]);
  }
  double integral = 0, area = 0;
  for (long j = long(std::floor(y0)); j <= long(std::floor(y1)); ++j)
    for (long i = long(std::floor(x0)); i <= long(std::floor(x1)); ++i) {
      std::vector<std::array<double, 2>> poly = tri;
      auto clip = [&](int axis, double v, bool keepGreater) {
        std::vector<std::array<double, 2>> outp;
        for (size_t k = 0; k < poly.size(); ++k) {
          auto P = poly[k], Q = poly[(k + 1) % poly.size()];
          bool pin = keepGreater ? P[axis] >= v : P[axis] <= v;
          bool qin = keepGreater ? Q[axis] >= v : Q[axis] <= v;
          if (pin) outp.push_back(P);
          if (pin != qin) {
            double t = (v - P[axis]) / (Q[axis] - P[axis]);
            outp.push_back({P[0] + t * (Q[0] - P[0]), P[1] + t * (Q[1] - P[1])});
          }
        }
        poly = outp;
      };
      clip(0, double(i), true); if (poly.size() < 3) continue;
      clip(0, double(i + 1), false); if (poly.size() < 3) continue;
      clip(1, double(j), true); if (poly.size() < 3) continue;
      clip(1, double(j + 1), false); if (poly.size() < 3) continue;
      const double f00 = texel(i, j), f10 = texel(i + 1, j), f01 = texel(i, j + 1), f11 = texel(i + 1, j + 1);
      auto f = [&](double x, double y) {
        double fx = x - i, fy = y - j;
        return f00 * (1 - fx) * (1 - fy) + f10 * fx * (1 - fy) + f01 * (1 - fx) * fy + f11 * fx * fy;
      };
      for (size_t k = 1; k + 1 < poly.size(); ++k) {
        auto& A = poly[0]; auto& B = poly[k]; auto& C = poly[k + 1];
        double ar = 0.5 * std::abs((B[0] - A[0]) * (C[1] - A[1]) - (B[1] - A[1]) * (C[0] - A[0]));
        double q = (f((A[0] + B[0]) / 2, (A[1] + B[1]) / 2) + f((B[0] + C[0]) / 2, (B[1] + C[1]) / 2) +
                    f((C[0] + A[0]) / 2, (C[1] + A[1]) / 2)) / 3.0;
        integral += q * ar;
        area += ar;
      }
    }
  return integral / area;
}

std::shared_ptr<const color::ColorConfig> builtin() {
  unsetenv("OCIO");
  return color::loadColorConfig("");
}

struct Synthetic {
  test::TempDir dir;
  int W = 64, H = 64;
  std::vector<float> checker, gradient;
  std::string checkerPath, gradientPath, checkerAlphaPath;
  Synthetic() {
    checker.resize(size_t(W) * H * 3);
    gradient.resize(size_t(W) * H * 3);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c) {
          checker[(size_t(y) * W + x) * 3 + c] = ((x / 4 + y / 4) % 2) ? 0.9f : 0.1f;
          gradient[(size_t(y) * W + x) * 3 + c] = (x + 0.5f) / W * (c + 1) / 3.f;
        }
    checkerPath = dir / "checker.exr";
    gradientPath = dir / "gradient.exr";
    writeImage(checkerPath, W, H, 3, checker);
    writeImage(gradientPath, W, H, 3, gradient);
    std::vector<float> rgba(size_t(W) * H * 4, 1.f);
    for (size_t i = 0; i < size_t(W) * H; ++i)
      for (int c = 0; c < 3; ++c) rgba[i * 4 + c] = checker[i * 3 + c];
    checkerAlphaPath = dir / "checker_alpha.exr";
    writeImage(checkerAlphaPath, W, H, 4, rgba);
  }
};

}  // namespace

TEST(Bake, CheckerMeanMatchesExactIntegralAndBeatsOneLookup) {
  // Sampled path: the checker with an alpha channel (= 1) that is the material's alpha (alpha map = diffuse map)
  // weighs each sample by its alpha, so it is sampled (a map without an alpha in use takes the exact path:
  // ExactColourMeanIsTheTexelIntegralForAnySampleCount).
  Synthetic s;
  auto cfg = builtin();
  Material mat;
  mat.diffuse = {1, 1, 1};
  mat.diffuseMap.path = s.checkerAlphaPath;
  mat.alphaMap.path = s.checkerAlphaPath;
  // Triangles of different sizes and orientations, some crossing the [0,1] border (periodic wrap).
  std::vector<std::array<Vec2f, 3>> tris = {
      {Vec2f(0.1f, 0.1f), Vec2f(0.37f, 0.12f), Vec2f(0.2f, 0.41f)},
      {Vec2f(0.8f, 0.7f), Vec2f(1.23f, 0.75f), Vec2f(0.95f, 1.1f)},
      {Vec2f(-0.3f, 0.2f), Vec2f(0.05f, 0.26f), Vec2f(-0.1f, 0.5f)},
      {Vec2f(0.5f, 0.5f), Vec2f(0.53f, 0.51f), Vec2f(0.51f, 0.55f)}};
  Interrupter intr;
  double worst1 = 0, worstN = 0;
  for (const auto& t : tris) {
    const double exact = exactMean(s.checker, s.W, s.H, 3, 0, t[0], t[1], t[2]);
    Mesh m = triangle(t[0], t[1], t[2], mat);
    bake::BakeOptions one;
    one.minSamples = one.maxSamples = 1;
    bake::BakeOptions many;
    many.minSamples = 256;
    many.maxSamples = 256;
    auto r1 = bake::bakeAttributes(m, *cfg, one, intr);
    auto rN = bake::bakeAttributes(m, *cfg, many, intr);
    EXPECT_EQ(rN.samples, 256u);
    const float a1 = r1.mesh.albedo[TriMesh::FaceHandle(0)][0];
    const float aN = rN.mesh.albedo[TriMesh::FaceHandle(0)][0];
    worst1 = std::max(worst1, std::abs(a1 - exact) / exact);
    worstN = std::max(worstN, std::abs(aN - exact) / exact);
    EXPECT_NEAR(aN, exact, 0.01 * exact) << "triangle " << t[0] << " " << t[1] << " " << t[2];
  }
  EXPECT_LT(worstN, worst1);
  std::cout << "checker: worst relative error, 1 lookup " << worst1 << ", 256 samples " << worstN << "\n";
}

// Exact path (opaque RGB diffuse map, no alpha source: every sample weighs the same): the albedo is the exact
// area mean of the bilinear level-0 texture, the independent oracle's value, whatever the sample count, for
// triangles of any size and orientation, crossing the [0,1] border, spanning several periods or a sub-texel
// sliver; the specular map (another texture) likewise; opacity < 1 is the coverage.
TEST(Bake, ExactColourMeanIsTheTexelIntegralForAnySampleCount) {
  Synthetic s;
  auto cfg = builtin();
  Material mat;
  mat.diffuse = {0.5f, 1, 1};
  mat.specular = {1, 0.25f, 1};
  mat.opacity = 0.7f;
  mat.diffuseMap.path = s.checkerPath;
  mat.specularMap.path = s.gradientPath;
  const float t = 1.f / 64.f;
  std::vector<std::array<Vec2f, 3>> tris = {
      {Vec2f(0.1f, 0.1f), Vec2f(0.37f, 0.12f), Vec2f(0.2f, 0.41f)},
      {Vec2f(0.8f, 0.7f), Vec2f(1.23f, 0.75f), Vec2f(0.95f, 1.1f)},
      {Vec2f(-0.3f, 0.2f), Vec2f(0.05f, 0.26f), Vec2f(-0.1f, 0.5f)},
      {Vec2f(0.5f, 0.5f), Vec2f(0.53f, 0.51f), Vec2f(0.51f, 0.55f)},
      {Vec2f(-1.4f, -0.7f), Vec2f(1.9f, -0.2f), Vec2f(0.3f, 2.6f)},                          // several periods
      {Vec2f(0.0625f, 0.125f), Vec2f(0.0625f + 0.3f * t, 0.125f + 0.1f * t), Vec2f(0.0625f + 0.1f * t, 0.125f + 0.4f * t)},
      {Vec2f(0.2f, 0.3f), Vec2f(0.6f, 0.3f + 0.5f * t), Vec2f(0.9f, 0.3f + 0.2f * t)}};    // long sliver
  Interrupter intr;
  for (const auto& tr : tris) {
    Mesh m = triangle(tr[0], tr[1], tr[2], mat);
    for (int n : {1, 16, 256}) {
      bake::BakeOptions o;
      o.minSamples = o.maxSamples = n;
      auto r = bake::bakeAttributes(m, *cfg, o, intr);
      EXPECT_EQ(r.samples, uint64_t(n));
      const Rgb al = r.mesh.albedo[TriMesh::FaceHandle(0)];
      const Rgb sp = r.mesh.specular[TriMesh::FaceHandle(0)];
      for (int ch = 0; ch < 3; ++ch) {
        const double d = exactMean(s.checker, s.W, s.H, 3, ch, tr[0], tr[1], tr[2]);
        const double g = exactMean(s.gradient, s.W, s.H, 3, ch, tr[0], tr[1], tr[2]);
        EXPECT_NEAR(al[ch], mat.diffuse[ch] * d, 2e-6) << "triangle " << tr[0] << " " << tr[1] << " " << tr[2] << ", " << n;
        EXPECT_NEAR(sp[ch], mat.specular[ch] * g, 2e-6) << "triangle " << tr[0] << " " << tr[1] << " " << tr[2] << ", " << n;
      }
      EXPECT_EQ(r.coverage[0], 0.7f);
    }
  }
  // A footprint of 2000 periods (128000 texels across) keeps the sampled path (bounded cost): the mean of
  // the 0.1 / 0.9 checker, 0.5, within the sampling error.
  Mesh huge = triangle(Vec2f(-1000.f, -1000.f), Vec2f(1000.f, -1000.f), Vec2f(0.f, 1000.f), mat);
  bake::BakeOptions o;
  o.minSamples = o.maxSamples = 256;
  auto r = bake::bakeAttributes(huge, *cfg, o, intr);
  EXPECT_NEAR(r.mesh.albedo[TriMesh::FaceHandle(0)][0], 0.5f * 0.5f, 0.02f);
}

TEST(Bake, GradientMeanIsCentroidValueAndAdaptiveCountsFollowFootprint) {
  Synthetic s;
  auto cfg = builtin();
  Material mat;
  mat.diffuse = {0.5f, 1, 1};
  mat.diffuseMap.path = s.gradientPath;
  const Vec2f a(0.2f, 0.3f), b(0.7f, 0.35f), c(0.4f, 0.8f);
  Mesh m = triangle(a, b, c, mat);
  Interrupter intr;
  bake::BakeOptions o;  // defaults: adaptive 1..256
  auto r = bake::bakeAttributes(m, *cfg, o, intr);
  const Rgb al = r.mesh.albedo[TriMesh::FaceHandle(0)];
  for (int ch = 0; ch < 3; ++ch) {
    const double exact = exactMean(s.gradient, s.W, s.H, 3, ch, a, b, c);
    // The bilinear interpolant of a linear ramp is linear away from the wrap seam: mean = centroid value.
    const double centroidU = (a[0] + b[0] + c[0]) / 3.0;
    EXPECT_NEAR(exact, centroidU * (ch + 1) / 3.0, 1e-7);  // float UVs
    EXPECT_NEAR(al[ch], (ch == 0 ? 0.5 : 1.0) * exact, 2e-4);
  }
  // Footprint: UV area · 64² texels ≈ 0.1125·4096 = 461 texels → capped at the default 256 samples.
  EXPECT_EQ(r.samples, 256u);
  EXPECT_EQ(bake::samplesForFootprint(0.2, o), 1);
  EXPECT_EQ(bake::samplesForFootprint(10, o), 16);
  EXPECT_EQ(bake::samplesForFootprint(1e6, o), 256);
  o.maxSamples = 64;
  EXPECT_EQ(bake::samplesForFootprint(1e6, o), 64);
  o.minSamples = 10;
  EXPECT_EQ(bake::samplesForFootprint(0, o), 16);
}

// Faces covering at most one texel get one sample by default (samples ∝ footprint), and that sample, a
// MIP-filtered lookup matching the face's UV extent, equals the dense 256-sample mean (and the exact
// texel integral) within a small fraction of the texture's contrast, wherever the face lies on the checker.
TEST(Bake, SubTexelFaceWithOneSampleMatchesDenseBake) {
  Synthetic s;
  auto cfg = builtin();
  Material mat;
  mat.diffuse = {1, 1, 1};
  mat.diffuseMap.path = s.checkerAlphaPath;  // sampled path (see CheckerMean...)
  mat.alphaMap.path = s.checkerAlphaPath;
  Interrupter intr;
  const float t = 1.f / 64.f;  // one texel
  double worst = 0, mean = 0;
  int n = 0;
  for (float x0 : {0.11f, 0.0625f - 0.3f * t, 0.5f + 0.1f * t, 0.73f})
    for (float y0 : {0.2f, 0.125f - 0.5f * t, 0.91f}) {
      const Vec2f a(x0, y0), b(x0 + 1.2f * t, y0 + 0.2f * t), c(x0 + 0.3f * t, y0 + 1.1f * t);  // ≈ 0.63 texel
      Mesh m = triangle(a, b, c, mat);
      bake::BakeOptions few;  // defaults: adaptive
      bake::BakeOptions dense;
      dense.minSamples = dense.maxSamples = 256;
      auto r1 = bake::bakeAttributes(m, *cfg, few, intr);
      auto rN = bake::bakeAttributes(m, *cfg, dense, intr);
      EXPECT_EQ(r1.samples, 1u);
      const double a1 = r1.mesh.albedo[TriMesh::FaceHandle(0)][0];
      const double aN = rN.mesh.albedo[TriMesh::FaceHandle(0)][0];
      const double exact = exactMean(s.checker, s.W, s.H, 3, 0, a, b, c);
      EXPECT_NEAR(aN, exact, 0.01 * 0.8);
      // Worst case: a face straddling a 0.1 -> 0.9 checker edge, where the value swings across the texel.
      EXPECT_NEAR(a1, aN, 0.1 * 0.8) << "face at " << a;  // 10% of the checker's contrast (0.9 - 0.1)
      worst = std::max(worst, std::abs(a1 - aN));
      mean += std::abs(a1 - aN);
      ++n;
    }
  mean /= n;
  EXPECT_LT(mean, 0.03 * 0.8);
  std::cout << "sub-texel faces: |1 sample - 256 samples| worst " << worst << ", mean " << mean << " over " << n << " faces\n";
}

TEST(Bake, UntexturedRoughnessGivesClosedFormSggx) {
  auto cfg = builtin();
  Material mat;
  mat.diffuse = {0.2f, 0.4f, 0.6f};
  mat.specular = {0.04f, 0.04f, 0.04f};
  mat.roughness = 0.3f;
  Mesh m = triangle(Vec2f(0, 0), Vec2f(1, 0), Vec2f(0, 1), mat);
  // Tilt the triangle so that n is not axis-aligned.
  for (auto v : m.om().vertices()) {
    auto p = m.om().point(v);
    m.editOm().point(v) = Vec3d(p[0], p[1] * 0.6, p[1] * 0.8 + 0.3 * p[0]);
  }
  Interrupter intr;
  auto r = bake::bakeAttributes(m, *cfg, {}, intr);
  auto f = TriMesh::FaceHandle(0);
  auto h = r.mesh.om().halfedge_handle(f);
  Vec3d p0 = r.mesh.om().point(r.mesh.om().from_vertex_handle(h));
  Vec3d p1 = r.mesh.om().point(r.mesh.om().to_vertex_handle(h));
  Vec3d p2 = r.mesh.om().point(r.mesh.om().to_vertex_handle(r.mesh.om().next_halfedge_handle(h)));
  Vec3d n = OpenMesh::cross(p1 - p0, p2 - p0).normalized();
  Sggx want = surfaceSggx(n, 0.3, 1e-4);
  Sggx got = r.mesh.sggx[f];
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(got[i], want[i], 1e-6) << i;
  EXPECT_EQ(r.mesh.albedo[f], mat.diffuse);
  EXPECT_EQ(r.mesh.coverage[f], 1.f);
  EXPECT_EQ(r.mesh.colorSpace, "lin_rec709");
}

TEST(Bake, NormalMapTiltsAndRoughensSggx) {
  test::TempDir d;
  auto cfg = builtin();
  const int W = 32;
  // Constant tilted normal (x, y, z) = (0.6, 0, 0.8) encoded as (n + 1) / 2.
  std::vector<float> tilt(size_t(W) * W * 3);
  // Bumpy map: normals alternate between tilted +x and −x per texel column (mean normal = n).
  std::vector<float> bumpy(size_t(W) * W * 3);
  std::vector<float> flat(size_t(W) * W * 3);
  for (int y = 0; y < W; ++y)
    for (int x = 0; x < W; ++x) {
      float* t = &tilt[(size_t(y) * W + x) * 3];
      t[0] = 0.8f; t[1] = 0.5f; t[2] = 0.9f;
      float* b = &bumpy[(size_t(y) * W + x) * 3];
      float sx = ((x / 8) % 2) ? 0.6f : -0.6f;  // 16-texel period: resolved by the samples
      b[0] = (sx + 1) / 2; b[1] = 0.5f; b[2] = 0.9f;
      float* f = &flat[(size_t(y) * W + x) * 3];
      f[0] = 0.5f; f[1] = 0.5f; f[2] = 1.f;
    }
  writeImage(d / "tilt.exr", W, W, 3, tilt);
  writeImage(d / "bumpy.exr", W, W, 3, bumpy);
  writeImage(d / "flat.exr", W, W, 3, flat);
  Interrupter intr;
  const double alpha = 0.2;
  auto bakeWith = [&](const std::string& nm, int samples = 256) {
    Material mat;
    mat.roughness = float(alpha);
    if (!nm.empty()) mat.normalMap.path = d / nm;
    Mesh m = triangle(Vec2f(0.1f, 0.1f), Vec2f(0.9f, 0.1f), Vec2f(0.1f, 0.9f), mat);
    bake::BakeOptions o;
    o.minSamples = o.maxSamples = samples;
    auto r = bake::bakeAttributes(m, *cfg, o, intr);
    return r.mesh.sggx[TriMesh::FaceHandle(0)];
  };
  const Sggx none = bakeWith(""), flatS = bakeWith("flat.exr"), tiltS = bakeWith("tilt.exr"), bump = bakeWith("bumpy.exr");
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(flatS[i], none[i], 1e-5) << i;
  // Tangent frame: u = x, v = y → T = x̂, B = ŷ, n = ẑ: tilted normal (0.6, 0, 0.8).
  Sggx want = surfaceSggx(Vec3d(0.6, 0, 0.8), alpha, 1e-4);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(tiltS[i], want[i], 2e-3) << i;
  // Bumpy: the mean normal stays ẑ (no xz term) but the spread along x grows: S_xx up, S_zz down.
  // Closed form for normals (±0.6, 0, 0.8) in equal parts: S_xx = 0.36 (1 − α²) + α² + ε.
  EXPECT_NEAR(bump[kSxx], 0.36 * (1 - alpha * alpha) + alpha * alpha + 1e-4, 0.03);
  EXPECT_NEAR(bump[kSzz], 0.64 * (1 - alpha * alpha) + alpha * alpha + 1e-4, 0.03);
  EXPECT_GT(bump[kSxx], none[kSxx] + 0.3);
  // Opposite tilts mostly cancel in the off-diagonal term (the triangle covers the two signs
  // with somewhat unequal areas), unlike the one-sided tilt.
  EXPECT_LT(std::abs(bump[kSxz]), 0.25 * std::abs(tiltS[kSxz]));
  EXPECT_NEAR(bump[kSyy], none[kSyy], 1e-3);
  // The normal spread survives few samples: one or four lookups, each MIP-filtering many stripes, give the
  // same closed form (the prepared map holds normal moments, which filter linearly; averaging the encoded
  // normals instead would give the flat S_xx = α² + ε).
  for (int n : {1, 4}) {
    const Sggx few = bakeWith("bumpy.exr", n);
    EXPECT_NEAR(few[kSxx], 0.36 * (1 - alpha * alpha) + alpha * alpha + 1e-4, 0.03) << n << " samples";
    EXPECT_NEAR(few[kSzz], 0.64 * (1 - alpha * alpha) + alpha * alpha + 1e-4, 0.03) << n << " samples";
    EXPECT_NEAR(few[kSyy], none[kSyy], 1e-3) << n << " samples";
  }
  // Trace is preserved up to the roughness mix: tr S = 1 + 2α² + 3ε for any unit normal.
  for (const Sggx& S : {none, tiltS, bump})
    EXPECT_NEAR(S[0] + S[1] + S[2], 1 + 2 * alpha * alpha + 3e-4, 2e-3);
}

TEST(Bake, PaletteAlphaCoverageFromTrnsPng) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  const std::string png = test::assetPath("oak_medium/oak_color.png");
  // OIIO delivers the tRNS transparency as a 4th channel.
  OIIO::ImageBuf img(png);
  ASSERT_TRUE(img.read(0, 0, true, OIIO::TypeDesc::FLOAT));
  ASSERT_EQ(img.spec().nchannels, 4);
  auto st = OIIO::ImageBufAlgo::computePixelStats(img);
  const double meanAlpha = st.avg[3];
  EXPECT_GT(meanAlpha, 0.05);
  EXPECT_LT(meanAlpha, 0.95);
  auto cfg = builtin();
  Material mat;
  mat.diffuseMap.path = png;
  mat.alphaMap.path = png;
  // Two triangles covering the whole texture: their coverage-area-mean is the image's mean alpha.
  Mesh m = unitSquare(mat);
  ASSERT_EQ(m.faceCount(), 2u);
  Interrupter intr;
  bake::BakeOptions o;
  o.maxSamples = 1024;
  auto r = bake::bakeAttributes(m, *cfg, o, intr);
  ASSERT_EQ(r.coverage.size(), 2u);
  EXPECT_NEAR(0.5 * (r.coverage[0] + r.coverage[1]), meanAlpha, 0.01);
  EXPECT_EQ(r.mesh.coverage[TriMesh::FaceHandle(1)], r.coverage[1]);
  // The texture's report names the texture_paint role of the built-in config.
  bool found = false;
  for (const auto& t : r.textures)
    if (t.slot == "diffuse") {
      EXPECT_EQ(t.colorSpace, "srgb_tx");
      EXPECT_EQ(t.reason, "role texture_paint");
      found = true;
    }
  EXPECT_TRUE(found);
}

// A colour map's alpha channel counts only where it is the material's alpha (alpha map = the diffuse map, as
// glTF MASK / BLEND and an MTL map_d naming the map_Kd file): closed forms on uniform-colour textures over two
// triangles covering the whole texture.
// - Straight-alpha PNG, colour sRGB 153/255 everywhere, alpha a checker of 0 / 255: an opaque material (no alpha
//   map) bakes the colour itself (alpha-0 texels keep their colour), coverage 1; with the map as alpha map the
//   colour is the same (alpha-weighted mean of a uniform colour) and the coverage the checker's mean, 1/2.
// - Associated-alpha EXR (stored colour 0.3 = straight 0.6 x alpha 0.5): the alpha material bakes the straight
//   colour 0.6 and coverage 0.5 (not 0.3: premultiplied twice); the opaque one the stored RGB, 0.3.
// - An RGB map named as the alpha map (a glTF MASK / BLEND material with an RGB base colour image) has no alpha:
//   coverage 1 (not its red channel), in the bake and in alpha::AlphaMaps (voxelizer, renders) alike.
TEST(Bake, ColourMapAlphaOnlyWhereItIsTheMaterialsAlpha) {
  test::TempDir d;
  const int W = 64;
  auto writeStraightPng = [&](const std::string& path, const std::vector<float>& px) {
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(W, W, 4, OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:UnassociatedAlpha", 1);  // the values are straight: written as they are
    ASSERT_TRUE(out->open(path, spec)) << out->geterror();
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
    out->close();
  };
  std::vector<float> png(size_t(W) * W * 4), exr(size_t(W) * W * 4), rgb(size_t(W) * W * 3);
  for (int y = 0; y < W; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      for (int c = 0; c < 3; ++c) png[i * 4 + c] = 153.f / 255.f, exr[i * 4 + c] = 0.3f;
      png[i * 4 + 3] = ((x / 8 + y / 8) % 2) ? 1.f : 0.f;
      exr[i * 4 + 3] = 0.5f;
      for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = ((x / 8 + y / 8) % 2) ? 0.8f : 0.2f;
    }
  const std::string pngPath = d / "straight.png", exrPath = d / "assoc.exr", rgbPath = d / "rgb.exr";
  writeStraightPng(pngPath, png);
  writeImage(exrPath, W, W, 4, exr);
  writeImage(rgbPath, W, W, 3, rgb);
  {  // the files are what the test means: the PNG's alpha straight, the EXR's colour as stored
    OIIO::ImageSpec hint;
    hint.attribute("oiio:UnassociatedAlpha", 1);
    OIIO::ImageBuf bs(pngPath, 0, 0, nullptr, &hint);
    ASSERT_TRUE(bs.read(0, 0, true, OIIO::TypeDesc::FLOAT));
    float p0[4];
    bs.getpixel(0, 0, p0);  // texel (0, 0): alpha 0, colour kept
    EXPECT_NEAR(p0[0], 0.6f, 1e-6);
    EXPECT_EQ(p0[3], 0.f);
  }
  auto cfg = builtin();
  const double srgb = std::pow((0.6 + 0.055) / 1.055, 2.4);  // sRGB 153/255 decoded (IEC 61966-2-1)
  Interrupter intr;
  auto bakeSquare = [&](const std::string& diffuse, bool alphaIsDiffuse) {
    Material mat;
    mat.diffuse = {1, 1, 1};
    mat.diffuseMap.path = diffuse;
    if (alphaIsDiffuse) mat.alphaMap.path = diffuse;
    Mesh m = unitSquare(mat);
    bake::BakeOptions o;
    o.minSamples = o.maxSamples = 1024;
    auto r = bake::bakeAttributes(m, *cfg, o, intr);
    std::array<double, 2> out{};
    for (int f = 0; f < 2; ++f) {
      out[0] += 0.5 * r.mesh.albedo[TriMesh::FaceHandle(f)][1];
      out[1] += 0.5 * r.mesh.coverage[TriMesh::FaceHandle(f)];
    }
    if (alphaIsDiffuse) {  // the voxelizer's and the renders' alpha agree with the bake's on being there at all
      alpha::AlphaMaps maps(m);
      EXPECT_EQ(maps.mapOfMaterial(0) >= 0, diffuse != rgbPath) << diffuse;
    }
    return out;
  };
  const auto pngOpaque = bakeSquare(pngPath, false), pngAlpha = bakeSquare(pngPath, true);
  EXPECT_NEAR(pngOpaque[0], srgb, 2e-4);
  EXPECT_EQ(pngOpaque[1], 1.0);
  EXPECT_NEAR(pngAlpha[0], srgb, 2e-4);
  EXPECT_NEAR(pngAlpha[1], 0.5, 0.02);
  const auto exrOpaque = bakeSquare(exrPath, false), exrAlpha = bakeSquare(exrPath, true);
  EXPECT_NEAR(exrOpaque[0], 0.3, 1e-5);
  EXPECT_NEAR(exrAlpha[0], 0.6, 1e-4);
  EXPECT_NEAR(exrAlpha[1], 0.5, 1e-4);
  const auto rgbAlpha = bakeSquare(rgbPath, true);
  EXPECT_EQ(rgbAlpha[1], 1.0);
  EXPECT_NEAR(rgbAlpha[0], 0.5, 1e-3);
}

TEST(Bake, MissingTextureErrorNamesFileAndMaterialOrFallsBack) {
  auto cfg = builtin();
  Material mat;
  mat.name = "bark";
  mat.location = "tree.mtl:3";
  mat.diffuse = {0.3f, 0.2f, 0.1f};
  mat.diffuseMap.path = "/nonexistent/dir/bark_color.jpg";
  Mesh m = triangle(Vec2f(0, 0), Vec2f(1, 0), Vec2f(0, 1), mat);
  Interrupter intr;
  try {
    bake::bakeAttributes(m, *cfg, {}, intr);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "/nonexistent/dir/bark_color.jpg");
    EXPECT_NE(std::string(e.what()).find("'bark'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("tree.mtl:3"), std::string::npos) << e.what();
  }
  bake::BakeOptions o;
  o.missing = bake::MissingTexture::Constant;
  auto r = bake::bakeAttributes(m, *cfg, o, intr);
  EXPECT_EQ(r.mesh.albedo[TriMesh::FaceHandle(0)], mat.diffuse);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("bark_color.jpg"), std::string::npos);
}

TEST(Bake, DeterministicAcrossThreadCountsOnAsset) {
  LODGRAPH_REQUIRE_SHARED("assets/bush_1");
  Interrupter intr;
  ReadMeshResult rm = readMeshFile(test::assetPath("bush_1/bush_1.obj"), {}, intr);
  auto cfg = builtin();
  bake::BakeOptions o;
  o.maxSamples = 16;
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    return bake::bakeAttributes(rm.mesh, *cfg, o, intr);
  };
  auto a = run(1), b = run(2);
  ASSERT_EQ(a.mesh.faceCount(), 13872u);
  size_t leavesPartial = 0;
  for (auto f : a.mesh.om().faces()) {
    ASSERT_EQ(a.mesh.albedo[f], b.mesh.albedo[f]);
    ASSERT_EQ(a.mesh.sggx[f], b.mesh.sggx[f]);
    ASSERT_EQ(a.coverage[f.idx()], b.coverage[f.idx()]);
    const float c = a.coverage[f.idx()];
    ASSERT_GE(c, 0.f);
    ASSERT_LE(c, 1.f);
    if (c < 0.99f) ++leavesPartial;
  }
  EXPECT_GT(leavesPartial, 1000u);  // leaf quads are alpha-textured
  EXPECT_EQ(a.samples, b.samples);
}
