// Density fit of paper Sec. 5.4 against closed forms and an independent brute-force sphere integral.
#include <cmath>
#include <cstdio>
#include <random>

#include "test_support.hpp"
#include "voxel/density_fit.hpp"

using namespace lodgraph::voxel;

namespace {
using S6 = std::array<double, 6>;

// Independent brute force: midpoint rule in world-frame (z, phi), no eigen-decomposition.
double bruteTransmittance(const S6& S, double a, int nz = 1500, int nphi = 3000) {
  double sum = 0;
  for (int i = 0; i < nz; ++i) {
    double z = -1 + (i + 0.5) * 2.0 / nz, s = std::sqrt(1 - z * z);
    for (int j = 0; j < nphi; ++j) {
      double ph = (j + 0.5) * 2 * M_PI / nphi, x = s * std::cos(ph), y = s * std::sin(ph);
      double q = S[0] * x * x + S[1] * y * y + S[2] * z * z + 2 * (S[3] * x * y + S[4] * x * z + S[5] * y * z);
      sum += std::exp(-a * std::sqrt(std::max(q, 0.0)));
    }
  }
  return sum / (double(nz) * nphi);
}

// Largest eigenvalue by power iteration (independent of eigenSym3).
double powerMaxEigen(const S6& S) {
  double v[3] = {0.3, 0.5, 0.8};
  double lam = 0;
  for (int it = 0; it < 2000; ++it) {
    double w[3] = {S[0] * v[0] + S[3] * v[1] + S[4] * v[2], S[3] * v[0] + S[1] * v[1] + S[5] * v[2],
                   S[4] * v[0] + S[5] * v[1] + S[2] * v[2]};
    double n = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (int k = 0; k < 3; ++k) v[k] = w[k] / n;
    lam = n;
  }
  return lam;
}
}  // namespace

TEST(DensityFit, IsotropicClosedForm) {
  OctantQuadrature q(12);
  const double l = 0.37;
  for (double P : {1e-4, 0.01, 0.1, 0.5, 0.9, 0.99, 0.9975}) {
    auto fit = fitDensity(P, {1, 1, 1, 0, 0, 0}, l, q);
    double expect = -std::log(1 - P) / l;
    EXPECT_NEAR(fit.density / expect, 1.0, 1e-4) << "Pocc " << P;
  }
  // Isotropic magnitude goes into the density: S = 4 I has σ = 2 before normalisation; after
  // normalisation S = I and ρ is the same as for I.
  auto f4 = fitDensity(0.5, {4, 4, 4, 0, 0, 0}, l, q);
  EXPECT_NEAR(f4.density, -std::log(0.5) / l, 1e-4 * f4.density);
  EXPECT_NEAR(f4.S[0], 1.0, 1e-6);
}

TEST(DensityFit, FlatClosedForm) {
  OctantQuadrature q(12);
  const double l = 1.0;
  // Flat S = n nᵀ for a non-axis-aligned n: Pocc = 1 − (1 − e^−a)/a with a = ρ l.
  double n[3] = {1, 2, 3};
  double len = std::sqrt(14.0);
  for (auto& x : n) x /= len;
  S6 S = {n[0] * n[0], n[1] * n[1], n[2] * n[2], n[0] * n[1], n[0] * n[2], n[1] * n[2]};
  for (double a : {0.01, 0.3, 1.0, 3.0, 10.0, 50.0, 300.0}) {
    double P = 1 - (1 - std::exp(-a)) / a;
    auto fit = fitDensity(P, S, l, q);
    EXPECT_NEAR(fit.density * l / a, 1.0, 1e-4) << "a " << a;
  }
}

// High ray counts: the capped Pocc of a fully occluded flat voxel, 1 - 1/(2 rays), has a = rho l ~ 2 rays (4000 at
// 2000 rays). The quadrature built for that range meets the flat closed form to 1e-4; the default panels (built
// for a few hundred) do not: the check below needs the extra panels.
TEST(DensityFit, FlatClosedFormAtHighRayCounts) {
  const double l = 1.0;
  double n[3] = {1, 2, 3};
  double len = std::sqrt(14.0);
  for (auto& x : n) x /= len;
  S6 S = {n[0] * n[0], n[1] * n[1], n[2] * n[2], n[0] * n[1], n[0] * n[2], n[1] * n[2]};
  const OctantQuadrature wide(12, 2.0 * 2000), narrow(12);
  EXPECT_LT(wide.finestPanel, narrow.finestPanel);
  double worstNarrow = 0;
  for (double a : {300.0, 1000.0, 2000.0, 4000.0}) {
    double P = 1 - (1 - std::exp(-a)) / a;
    EXPECT_NEAR(fitDensity(P, S, l, wide).density * l / a, 1.0, 1e-4) << "a " << a;
    worstNarrow = std::max(worstNarrow, std::abs(fitDensity(P, S, l, narrow).density * l / a - 1.0));
  }
  std::printf("flat a up to 4000: default panels worst relative density error %.4f\n", worstNarrow);
  EXPECT_GT(worstNarrow, 0.05);  // the default panels alone are far off at a = 4000
  // Up to a few hundred the default panels are kept exactly (the same nodes: the same densities).
  EXPECT_EQ(OctantQuadrature(12, 320.0).w, narrow.w);
}

TEST(DensityFit, AnisotropicMatchesBruteForce) {
  OctantQuadrature q(12);
  const double l = 0.5;
  for (S6 S : {S6{0.15, 1, 0.8, 0, 0, 0}, S6{1, 0.35, 0.32, 0.52, 0.44, 0.2}}) {
    double lmax = powerMaxEigen(S);
    S6 Sn = S;
    for (auto& x : Sn) x /= lmax;
    for (double a : {0.05, 0.7, 2.5, 8.0}) {  // a = ρ l for the normalised matrix
      double P = 1 - bruteTransmittance(Sn, a);
      auto fit = fitDensity(P, S, l, q);
      EXPECT_NEAR(fit.density * l / a, 1.0, 1e-4) << "S[0] " << S[0] << " a " << a;
      // Output S is normalised: largest eigenvalue 1, same eigenvectors (S / λmax).
      S6 out;
      for (int k = 0; k < 6; ++k) out[k] = fit.S[k];
      EXPECT_NEAR(powerMaxEigen(out), 1.0, 1e-5);
      for (int k = 0; k < 6; ++k) EXPECT_NEAR(out[k], Sn[k], 1e-6);
    }
  }
}

TEST(DensityFit, QuadratureConvergedAndEigenDecomposition) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int t = 0; t < 50; ++t) {
    // Random SPD matrix A Aᵀ.
    double A[3][3];
    for (auto& r : A)
      for (auto& x : r) x = U(rng);
    S6 S = {0, 0, 0, 0, 0, 0};
    auto m = [&](int i, int j) { return A[i][0] * A[j][0] + A[i][1] * A[j][1] + A[i][2] * A[j][2]; };
    S = {m(0, 0), m(1, 1), m(2, 2), m(0, 1), m(0, 2), m(1, 2)};
    std::array<double, 3> ev;
    std::array<std::array<double, 3>, 3> V;
    eigenSym3(S, ev, V);
    EXPECT_LE(ev[0], ev[1]);
    EXPECT_LE(ev[1], ev[2]);
    EXPECT_NEAR(ev[2], powerMaxEigen(S), 1e-8 * ev[2] + 1e-10);
    auto rec = [&](int i, int j) { return V[i][0] * ev[0] * V[j][0] + V[i][1] * ev[1] * V[j][1] + V[i][2] * ev[2] * V[j][2]; };
    double rs[6] = {rec(0, 0), rec(1, 1), rec(2, 2), rec(0, 1), rec(0, 2), rec(1, 2)};
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(rs[k], S[k], 1e-10);
    OctantQuadrature q12(12), q48(48);
    double P = 0.05 + 0.9 * (t / 50.0);
    double r12 = fitDensity(P, S, 1.0, q12).density, r48 = fitDensity(P, S, 1.0, q48).density;
    EXPECT_NEAR(r12 / r48, 1.0, 1e-4) << "trial " << t;
  }
}

TEST(DensityFit, SaturationCapAndZero) {
  OctantQuadrature q(12);
  EXPECT_EQ(fitDensity(0.0, {1, 1, 1, 0, 0, 0}, 1.0, q).density, 0.0);
  // Pocc = 1 with 200 rays saturates at the cap 1 − 1/400: ρ l = ln 400 for S = I.
  double cap = poccCap(200);
  EXPECT_DOUBLE_EQ(cap, 1 - 1.0 / 400);
  auto fit = fitDensity(cap, {1, 1, 1, 0, 0, 0}, 2.0, q);
  EXPECT_NEAR(fit.density * 2.0, std::log(400.0), 1e-4);
  EXPECT_THROW(fitDensity(1.0, {1, 1, 1, 0, 0, 0}, 1.0, q), lodgraph::ComputeError);
  // A zero mean SGGX (no orientation information) falls back to isotropic.
  auto z = fitDensity(0.5, {0, 0, 0, 0, 0, 0}, 1.0, q);
  EXPECT_NEAR(z.density, std::log(2.0), 1e-4);
}
