// Quasi-random (Owen-scrambled Sobol) ray sampling of the voxelizer (paper Sec. 5.3, Algorithm 1;
// nodes/voxel/qmc.hpp): net structure of the sequence, exactness of the cube-plus-Gaussian inverse
// CDF (Σ_i D_i = const), unbiasedness against a closed-form oracle, the Fig. 11 property, and the
// Pocc error of N Sobol rays vs 200 random rays on oak_medium.
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <tbb/global_control.h>

#include "io/ReadMesh.hpp"
#include "test_support.hpp"
#include "voxel_scenes.hpp"
#include "voxel/Voxelize.hpp"
#include "voxel/qmc.hpp"
#include "voxel/ray_voxelizer.hpp"
#include "voxel/voxel_embree.hpp"

using namespace lodgraph;
using namespace lodgraph::voxel;

using lodgraph::test::expectedPoccPlane;
using lodgraph::test::totalMass;

namespace {

voxel::TriangleSoup plane(double x0, double x1, double y0, double y1, double z, float coverage = 1.f) {
  return lodgraph::test::planeSoup(x0, x1, y0, y1, z, coverage);
}




double relStd(const std::vector<double>& x) {
  double m = 0, v = 0;
  for (double a : x) m += a;
  m /= x.size();
  for (double a : x) v += (a - m) * (a - m);
  return std::sqrt(v / (x.size() - 1)) / m;
}

}  // namespace

TEST(VoxelSobol, SequenceIsANetAndScramblingKeepsIt) {
  // The first 2^m points of Sobol dims (0,1) form a (0,m,2)-net: every elementary box of area 2^-m
  // holds exactly one point; every single dimension is a (0,m,1)-net. Owen scrambling preserves both.
  for (uint32_t scramble : {0u, 0x9e3779b9u, 0x12345678u}) {
    for (int m : {4, 6, 8}) {
      const uint32_t n = 1u << m;
      auto coord = [&](uint32_t i, int d) {
        uint32_t x = qmc::sobol(i, d);
        return scramble ? qmc::owenScramble(x, scramble * uint32_t(d + 1)) : x;
      };
      for (int a = 0; a <= m; ++a) {
        std::set<std::pair<uint32_t, uint32_t>> boxes;
        for (uint32_t i = 0; i < n; ++i) {
          uint32_t bx = a ? coord(i, 0) >> (32 - a) : 0, by = (m - a) ? coord(i, 1) >> (32 - (m - a)) : 0;
          boxes.insert({bx, by});
        }
        EXPECT_EQ(boxes.size(), n) << "m=" << m << " a=" << a << " scramble=" << scramble;
      }
      for (int d = 0; d < qmc::kSobolDims; ++d) {
        std::set<uint32_t> cells;
        for (uint32_t i = 0; i < n; ++i) cells.insert(coord(i, d) >> (32 - m));
        EXPECT_EQ(cells.size(), n) << "dim " << d << " m=" << m;
      }
    }
  }
  // Direction numbers against Joe & Kuo's table by hand: point i is the xor of V_k over the set bits k
  // of i, V_k = m_k / 2^(k+1) for k < s.
  EXPECT_EQ(qmc::sobol(1, 2), 0x80000000u);
  EXPECT_EQ(qmc::sobol(2, 2), 0xC0000000u);  // m2 = 3 -> 3/4
  EXPECT_EQ(qmc::sobol(3, 2), 0x40000000u);  // 1/2 xor 3/4 = 1/4
  EXPECT_EQ(qmc::sobol(2, 1), 0xC0000000u);  // dim 1 (s=1, m={1}): V1 = V0 ^ V0>>1 = 3/4
  EXPECT_EQ(qmc::sobol(4, 3), 0x20000000u);  // dim 3 m3 = 1 -> 1/8
  // Scrambling with different seeds gives different points (the per-voxel randomisation is active).
  EXPECT_NE(qmc::owenScramble(qmc::sobol(5, 0), 1), qmc::owenScramble(qmc::sobol(5, 0), 2));
}

TEST(VoxelSobol, CubeGaussInverseCdfIsExactBoxConvolution) {
  qmc::CubeGaussInverseCdf inv(0.6, 3.0);
  EXPECT_NEAR(inv.halfWidth(), 2.3, 1e-12);
  // Partition of unity: Σ_i D(x + i) = 1 for every x (the artifact-free property of Sec. 5.3).
  double worst = 0;
  for (int k = 0; k < 1000; ++k) {
    double x = -0.5 + (k + 0.37) / 1000.0, s = 0;
    for (int i = -3; i <= 3; ++i) s += inv.pdf(x + i);
    worst = std::max(worst, std::abs(s - 1));
  }
  EXPECT_LT(worst, 1e-9);
  // The pdf is close to the exact convolution of the box with the truncated Gaussian (independent
  // quadrature), and the inverse CDF inverts the integral of that pdf.
  auto exactPdf = [](double x) {
    const int n = 4000;
    double num = 0, den = 0;
    for (int i = 0; i < n; ++i) {
      double g = -3 + (i + 0.5) * 6.0 / n, w = std::exp(-0.5 * g * g);
      den += w;
      if (std::abs(x - 0.6 * g) <= 0.5) num += w;
    }
    return num / den;
  };
  for (double x : {-2.0, -1.1, -0.5, 0.0, 0.3, 0.9, 1.7}) EXPECT_NEAR(inv.pdf(x), exactPdf(x), 3e-3) << x;
  double cdf = 0, x = -inv.halfWidth();
  const int steps = 46000;
  const double dx = 2 * inv.halfWidth() / steps;
  int checked = 0;
  for (int s = 0; s < steps; ++s) {
    cdf += 0.5 * dx * (inv.pdf(x) + inv.pdf(x + dx));
    x += dx;
    if (s % 2300 == 1000) {
      EXPECT_NEAR(inv(cdf), x, 1e-6) << "u=" << cdf;
      ++checked;
    }
  }
  EXPECT_NEAR(cdf, 1.0, 1e-6);
  EXPECT_EQ(checked, 20);
  EXPECT_NEAR(inv(0.0), -2.3, 1e-9);
  EXPECT_NEAR(inv(std::nextafter(1.0, 0.0)), 2.3, 1e-6);
}

TEST(VoxelSobol, UnbiasedPlaneProfileAndFig11) {
  // Mean Pocc per layer across a plane over many seeds equals the closed-form expectation of
  // Algorithm 1 within the *random* estimator's standard error (so a bias that random sampling would
  // reveal at this sample size is excluded), and Σ Pocc stays constant over 16 sub-voxel offsets.
  Interrupter intr;
  const int R = 64, seeds = 8;
  const double zp = 0.3;
  std::map<int, double> layer;
  int cols = 0;
  for (int sd = 0; sd < seeds; ++sd) {
    VoxelizeParams p;
    p.voxelSize = 1.0;
    p.rays = R;
    p.seed = 1000 + sd;
    p.sampling = Sampling::Sobol;
    auto h = voxelize(plane(0, 16, 0, 16, zp), p, intr);
    EXPECT_EQ(h.sampling, "sobol");
    for (size_t v = 0; v < h.voxelCount(); ++v) {
      auto c = h.coords[v];
      if (c[0] < 4 || c[0] > 11 || c[1] < 4 || c[1] > 11) continue;
      layer[c[2]] += double(h.hits[v]) / h.rays[v];
    }
    cols += 64;
  }
  int checked = 0;
  for (int z = -4; z <= 3; ++z) {
    double e = expectedPoccPlane(zp - (z + 0.5));
    double m = layer[z] / cols;
    double se = std::sqrt(std::max(e * (1 - e), 1e-6) / (double(cols) * R));
    std::printf("sobol plane z=%d: mean %.5f expected %.5f (random SE %.5f)\n", z, m, e, se);
    EXPECT_NEAR(m, e, 3 * se + 2e-4) << "layer " << z;
    checked += e > 0.001;
  }
  EXPECT_GE(checked, 5);

  // Fig. 11: thin plane translated by 16 sub-voxel offsets; Σ Pocc relative std-dev < 1% with
  // N_strat = 128 Sobol rays, and below random sampling's at the same ray count.
  std::vector<double> sob, rnd;
  for (int k = 0; k < 16; ++k) {
    VoxelizeParams p;
    p.voxelSize = 1.0;
    p.rays = 128;
    p.seed = 11;
    p.sampling = Sampling::Sobol;
    auto s = plane(0, 16, 0, 16, 0.3 + k / 16.0);
    sob.push_back(totalMass(voxelize(s, p, intr)));
    p.sampling = Sampling::Random;
    rnd.push_back(totalMass(voxelize(s, p, intr)));
  }
  double a = relStd(sob), b = relStd(rnd);
  double mean = 0;
  for (double v : sob) mean += v / 16;
  std::printf("Fig.11 @128 rays: sobol relstd %.4f, random relstd %.4f, sobol mean %.3f (expected 128)\n", a, b, mean);
  EXPECT_NEAR(mean / 128.0, 1.0, 0.005);
  EXPECT_LT(a, 0.01);
  EXPECT_LT(a, b);
}

TEST(VoxelSobol, FewerRaysMatchTheErrorOf200RandomRaysOnOak) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  auto rm = readMeshFile(test::assetPath("oak_medium/oak_medium.obj"), io::BuildOptions{}, intr);
  auto soup = buildVoxelSoup(rm.mesh, VoxelFaceSelection::All, nullptr, nullptr);
  auto [lo, hi] = rm.mesh.bounds();
  const double ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  VoxelizeParams p;
  p.voxelSize = ext / 48;
  auto cand = candidateVoxels(soup, p.voxelSize, p.origin, Sampling::Random, intr);
  VoxelScene scene(soup);
  // Reference: 2048 Sobol rays with its own seed on every voxel of a subset that has some occlusion.
  std::vector<std::array<int32_t, 3>> sub;
  for (size_t i = 0; i < cand.size(); i += 6) sub.push_back(cand[i]);
  auto poccOf = [&](const std::vector<std::array<int32_t, 3>>& vox, int rays, Sampling s, uint64_t seed) {
    VoxelizeParams q = p;
    q.rays = rays;
    q.sampling = s;
    q.seed = seed;
    auto h = castVoxels(scene, soup, vox, q, intr);
    std::map<std::array<int32_t, 3>, double> m;
    for (size_t v = 0; v < h.voxelCount(); ++v) m[h.coords[v]] = double(h.hits[v]) / h.rays[v];
    std::vector<double> out;
    for (auto& c : vox) out.push_back(m.count(c) ? m[c] : 0.0);
    return out;
  };
  auto ref0 = poccOf(sub, 2048, Sampling::Sobol, 777);
  std::vector<std::array<int32_t, 3>> vox;
  std::vector<double> ref;
  for (size_t i = 0; i < sub.size(); ++i)
    if (ref0[i] > 0.02) {
      vox.push_back(sub[i]);
      ref.push_back(ref0[i]);
    }
  ASSERT_GT(vox.size(), 2500u);
  auto rms = [&](const std::vector<double>& x) {
    double e = 0;
    for (size_t i = 0; i < x.size(); ++i) e += (x[i] - ref[i]) * (x[i] - ref[i]);
    return std::sqrt(e / x.size());
  };
  auto mean = [](const std::vector<double>& x) {
    double m = 0;
    for (double v : x) m += v;
    return m / x.size();
  };
  auto rnd200 = poccOf(vox, 200, Sampling::Random, 1);
  const double eRnd = rms(rnd200);
  // The random estimator's RMS error matches its binomial standard deviation (sanity of the oracle).
  double binom = 0;
  for (double r : ref) binom += r * (1 - r) / 200;
  binom = std::sqrt(binom / ref.size());
  std::printf("oak_medium @48, %zu voxels: random 200 rays RMS %.5f (binomial %.5f)\n", vox.size(), eRnd, binom);
  EXPECT_NEAR(eRnd / binom, 1.0, 0.08);
  const int kStrat = 128;  // N_strat: the documented equivalent of 200 random rays
  for (int n : {32, 64, 96, kStrat, 200}) {
    auto s = poccOf(vox, n, Sampling::Sobol, 1);
    auto r = poccOf(vox, n, Sampling::Random, 2);
    std::printf("  %3d rays: sobol RMS %.5f  random RMS %.5f  (sobol/random-200 %.3f)  mean Pocc sobol %.5f random %.5f ref %.5f\n",
                n, rms(s), rms(r), rms(s) / eRnd, mean(s), mean(r), mean(ref));
    EXPECT_LT(rms(s), rms(r)) << n << " rays";
    if (n == kStrat) EXPECT_LE(rms(s), eRnd) << "N_strat Sobol rays must be at least as accurate as 200 random";
    // Unbiased: the mean over voxels equals the reference mean within the random estimator's
    // standard error at this ray count.
    double se = 0;
    for (double v : ref) se += v * (1 - v) / n;
    se = std::sqrt(se) / ref.size();
    EXPECT_NEAR(mean(s), mean(ref), 4 * se) << n << " rays";
    EXPECT_NEAR(mean(r), mean(ref), 4 * se) << n << " rays";
  }
}

TEST(VoxelSobol, LowerPerVoxelErrorThanRandomOnAPlane) {
  // Per-voxel Pocc error against the closed-form expectation, interior voxels of a large plane at 4
  // heights: Sobol's RMS error falls faster with the ray count than random sampling's 1/sqrt(N).
  Interrupter intr;
  auto rmsOf = [&](Sampling smp, int R) {
    double e2 = 0;
    int n = 0;
    for (int k = 0; k < 4; ++k) {
      double zp = 0.3 + k / 4.0;
      VoxelizeParams p;
      p.voxelSize = 1.0;
      p.rays = R;
      p.seed = 5 + k;
      p.sampling = smp;
      auto h = voxelize(plane(-8, 24, -8, 24, zp), p, intr);
      std::map<std::array<int32_t, 3>, double> m;
      for (size_t v = 0; v < h.voxelCount(); ++v) m[h.coords[v]] = double(h.hits[v]) / h.rays[v];
      for (int z = -2; z <= 2; ++z) {
        double e = expectedPoccPlane(zp - (z + 0.5));
        for (int x = 4; x < 12; ++x)
          for (int y = 4; y < 12; ++y) {
            auto it = m.find({x, y, z});
            double got = it == m.end() ? 0.0 : it->second;
            e2 += (got - e) * (got - e);
            ++n;
          }
      }
    }
    return std::sqrt(e2 / n);
  };
  double r64 = rmsOf(Sampling::Random, 64), s64 = rmsOf(Sampling::Sobol, 64);
  double r256 = rmsOf(Sampling::Random, 256), s256 = rmsOf(Sampling::Sobol, 256);
  std::printf("plane per-voxel RMS: 64 rays random %.5f sobol %.5f | 256 rays random %.5f sobol %.5f\n", r64, s64, r256, s256);
  EXPECT_LT(s64, 0.8 * r64);
  EXPECT_LT(s256, 0.5 * r256);
  EXPECT_LT(s256 / s64, 0.5 * 0.8);  // faster than random's 1/2 per 4x rays
}

TEST(VoxelSobol, DeterministicForThreadCounts) {
  // Sobol points are a pure function of (seed, voxel, ray index): same record bytes for 1 and 2
  // threads, and a different seed changes them.
  Interrupter intr;
  VoxelizeParams p;
  p.voxelSize = 0.5;
  p.rays = 128;
  p.seed = 4;
  p.sampling = Sampling::Sobol;
  auto s = plane(0, 8, 0, 8, 0.33);
  s.positions[2][2] = 3.1f;  // tilt one triangle
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    ByteWriter w;
    serializeVoxelHits(voxelize(s, p, intr), w);
    return w.take();
  };
  std::string one = run(1), two = run(2);
  EXPECT_EQ(one, two);
  p.seed = 5;
  EXPECT_NE(run(2), two);
}
