// Image-space metrics (issue 8; paper Fig. 12): zero on identical renders, closed-form values on
// known perturbations, refusal of mismatched cameras, heat-map colours.
#include <cmath>

#include "lodgraph/lodgraph.hpp"
#include "render/compare.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::render;

namespace {

// One camera of w×h; coverage a(x, y) and un-premultiplied colour c(x, y).
RenderImages makeRender(int w, int h, const std::function<double(int, int)>& a,
                        const std::function<std::array<double, 3>(int, int)>& col, int cameras = 1) {
  RenderImages r;
  for (int ci = 0; ci < cameras; ++ci) {
    Camera c;
    c.width = w;
    c.height = h;
    c.pixelSize = 0.1;
    c.center = {0, 0, double(ci)};
    r.cameras.push_back(c);
    Image cov, sh;
    cov.width = sh.width = w;
    cov.height = sh.height = h;
    cov.channels = 1;
    sh.channels = 4;
    cov.pixels.resize(size_t(w) * h);
    sh.pixels.resize(size_t(w) * h * 4);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y) * w + x;
        const double al = a(x, y);
        const auto cc = col(x, y);
        cov.pixels[i] = float(al);
        for (int k = 0; k < 3; ++k) sh.pixels[i * 4 + k] = float(cc[k] * al);
        sh.pixels[i * 4 + 3] = float(al);
      }
    r.coverage.push_back(cov);
    r.shaded.push_back(sh);
  }
  return r;
}

// A disc-ish object: coverage 0.5 in a 10×6 block, 1 in a 4×4 block inside, 0 elsewhere.
double refAlpha(int x, int y) {
  if (x >= 5 && x < 9 && y >= 3 && y < 7) return 1.0;
  if (x >= 2 && x < 12 && y >= 2 && y < 8) return 0.5;
  return 0.0;
}
std::array<double, 3> refColor(int x, int y) { return {0.2 + 0.01 * x, 0.4, 0.1 + 0.02 * y}; }

}  // namespace

TEST(CompareRenders, IdenticalRendersHaveZeroError) {
  auto a = makeRender(16, 10, refAlpha, refColor, 3);
  auto m = compareRenders(a, a);
  ASSERT_EQ(m.size(), 3u);
  for (const auto& c : m) {
    EXPECT_EQ(c.coverageError, 0.0);
    EXPECT_EQ(c.coverageBias, 0.0);
    EXPECT_EQ(c.colorError, 0.0);
    EXPECT_EQ(c.colorErrorWeighted, 0.0);
    EXPECT_EQ(c.objectPixels, 60u);
    EXPECT_EQ(c.bothPixels, 60u);
  }
  auto j = metricsTable(m);
  EXPECT_EQ(j["mean"]["coverage_error"].get<double>(), 0.0);
  EXPECT_EQ(j["pooled"]["coverage_bias"].get<double>(), 0.0);
}

TEST(CompareRenders, ScaledCoverageAndShiftedColourGiveTheClosedFormValues) {
  auto ref = makeRender(16, 10, refAlpha, refColor);
  // LoD: coverage × 0.8 and +0.09 on green (un-premultiplied) → bias −0.2, coverage error
  // 0.2·mean(α_ref over object pixels), colour error 0.09/3 everywhere both are covered.
  auto lod = makeRender(
      16, 10, [](int x, int y) { return 0.8 * refAlpha(x, y); },
      [](int x, int y) {
        auto c = refColor(x, y);
        c[1] += 0.09;
        return c;
      });
  auto m = compareRenders(ref, lod)[0];
  double sumRef = 16 * 1.0 + 44 * 0.5;  // 16 opaque + 44 half pixels
  EXPECT_NEAR(m.coverageBias, -0.2, 1e-6);
  EXPECT_NEAR(m.coverageError, 0.2 * sumRef / 60.0, 1e-6);
  EXPECT_NEAR(m.colorError, 0.03, 1e-6);
  EXPECT_NEAR(m.colorErrorWeighted, 0.03, 1e-6);
  // A LoD that misses the opaque core and adds a ring of 0.25 outside the object.
  auto lod2 = makeRender(
      16, 10,
      [](int x, int y) {
        if (x >= 5 && x < 9 && y >= 3 && y < 7) return 0.0;
        if (refAlpha(x, y) > 0) return refAlpha(x, y);
        if (x >= 1 && x < 13 && y >= 1 && y < 9) return 0.25;
        return 0.0;
      },
      refColor);
  auto m2 = compareRenders(ref, lod2)[0];
  const double ring = 12 * 8 - 60;  // pixels of the ring
  EXPECT_EQ(m2.objectPixels, uint64_t(60 + ring));
  EXPECT_NEAR(m2.coverageError, (16 * 1.0 + ring * 0.25) / (60 + ring), 1e-6);
  EXPECT_NEAR(m2.coverageBias, (ring * 0.25 - 16) / sumRef, 1e-6);
  EXPECT_EQ(m2.bothPixels, 44u);
  EXPECT_NEAR(m2.colorError, 0.0, 1e-6);
}

TEST(CompareRenders, EmptyReferenceAndMismatchedCameras) {
  auto empty = makeRender(8, 8, [](int, int) { return 0.0; }, refColor);
  auto some = makeRender(8, 8, [](int x, int) { return x == 3 ? 0.5 : 0.0; }, refColor);
  auto m = compareRenders(empty, some)[0];
  EXPECT_TRUE(m.refEmpty);
  EXPECT_EQ(m.coverageBias, 1.0);
  EXPECT_NEAR(m.coverageError, 0.5, 1e-7);
  auto other = makeRender(8, 9, refAlpha, refColor);
  EXPECT_THROW(compareRenders(empty, other), InputError);
  auto moved = some;
  moved.cameras[0].center[0] += 1.0;
  EXPECT_THROW(compareRenders(some, moved), InputError);
  auto two = makeRender(8, 8, refAlpha, refColor, 2);
  EXPECT_THROW(compareRenders(some, two), InputError);
}

TEST(CompareRenders, HeatmapIsWhiteWhereEqualRedWhereTheLodCoversMoreBlueWhereLess) {
  Image a, b;
  a.width = b.width = 3;
  a.height = b.height = 1;
  a.channels = b.channels = 1;
  a.pixels = {0.5f, 0.5f, 0.5f};
  b.pixels = {0.5f, 1.0f, 0.25f};
  Image h = coverageHeatmap(a, b, 0.5);
  EXPECT_EQ(h.pixels, (std::vector<float>{1, 1, 1, 1, 0, 0, 0.5f, 0.5f, 1}));
}
