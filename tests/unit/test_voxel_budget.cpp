// Voxelize's max_voxels limit (issue #9): candidateVoxelUpperBound is a true upper bound of the
// candidate set Algorithm 1 enumerates (paper Sec. 5.3), checked against the enumeration itself
// (independent oracle) on random soups of small and large triangles, for both samplings, and it is
// not uselessly loose (so the default cap does not refuse ordinary jobs).
#include <cstdio>
#include <random>

#include "lodgraph/interrupter.hpp"
#include "test_support.hpp"
#include "voxel/ray_voxelizer.hpp"
#include "voxel/voxel_budget.hpp"

using namespace lodgraph;

namespace {
voxel::TriangleSoup randomSoup(uint64_t seed, int n, float scale) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  voxel::TriangleSoup s;
  for (int t = 0; t < n; ++t) {
    float c[3] = {U(rng) * 3, U(rng) * 3, U(rng) * 3};
    for (int k = 0; k < 3; ++k) s.positions.push_back({c[0] + U(rng) * scale, c[1] + U(rng) * scale, c[2] + U(rng) * scale});
    s.triangles.push_back({uint32_t(3 * t), uint32_t(3 * t + 1), uint32_t(3 * t + 2)});
    s.faceIds.push_back(uint32_t(t));
    s.coverage.push_back(1.f);
  }
  s.faceCount = uint64_t(n);
  return s;
}
}  // namespace

TEST(VoxelBudget, UpperBoundsTheEnumeratedCandidatesAndIsNotLoose) {
  Interrupter intr;
  const std::array<double, 3> origin{0.1, -0.2, 0.3};
  double minRatio = 1e300, maxRatio = 0;
  for (auto s : {voxel::Sampling::Random, voxel::Sampling::Naive})
    for (float scale : {0.02f, 0.3f, 2.0f})      // triangles much smaller than, about, and much larger than r
      for (int n : {1, 7, 60}) {
        auto soup = randomSoup(uint64_t(n * 1000 + int(scale * 100)), n, scale);
        const double r = 0.1;
        const double exact = double(voxel::candidateVoxels(soup, r, origin, s, intr).size());
        const double bound = voxel::candidateVoxelUpperBound(soup, r, origin, s);
        SCOPED_TRACE("n " + std::to_string(n) + " scale " + std::to_string(scale));
        EXPECT_GE(bound, exact);
        EXPECT_LE(bound, 12.0 * exact);  // not uselessly loose (the ratios are printed below)
        minRatio = std::min(minRatio, bound / exact);
        maxRatio = std::max(maxRatio, bound / exact);
      }
  std::printf("bound / enumerated candidates: %.3f .. %.3f\n", minRatio, maxRatio);
}

TEST(VoxelBudget, ZeroCoverageAndEmptySoupsCostNothingNonFiniteIsInfinite) {
  auto soup = randomSoup(1, 5, 0.5f);
  for (auto& c : soup.coverage) c = 0.f;
  EXPECT_EQ(voxel::candidateVoxelUpperBound(soup, 0.1, {0, 0, 0}, voxel::Sampling::Random), 0.0);
  voxel::TriangleSoup empty;
  EXPECT_EQ(voxel::candidateVoxelUpperBound(empty, 0.1, {0, 0, 0}, voxel::Sampling::Random), 0.0);
  auto bad = randomSoup(2, 3, 0.5f);
  bad.positions[4][1] = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(std::isinf(voxel::candidateVoxelUpperBound(bad, 0.1, {0, 0, 0}, voxel::Sampling::Random)));
}

TEST(VoxelBudget, TenToTheTwelveCandidatesAreEstimatedWithoutEnumeration) {
  // A 1000 x 1000 triangle at r = 1e-3: ~7e12 voxels (the plane 5e11 voxel^2 times ~7 layers and more).
  voxel::TriangleSoup s;
  s.positions = {{0, 0, 0}, {1000, 0, 0}, {0, 1000, 0}};
  s.triangles = {{0, 1, 2}};
  s.faceIds = {0};
  s.coverage = {1.f};
  s.faceCount = 1;
  const double b = voxel::candidateVoxelUpperBound(s, 1e-3, {0, 0, 0}, voxel::Sampling::Random);
  EXPECT_GT(b, 3.5e12);  // at least the 7 layers of the 5e11-voxel half square the dilation guarantees
  EXPECT_LT(b, 2e13);
}
