// Quasi-random ray sampling per voxel for the voxelizer (paper Sec. 5.3, Algorithm 1, with its random
// numbers replaced by a randomised quasi-Monte Carlo point set; issue 6 "stratified sampling").
//
// Each voxel draws its rays from its own Owen-scrambled 5-D Sobol sequence (Joe & Kuo 2008 direction
// numbers, dimensions 1-5; hash-based nested uniform scrambling after Burley 2020 "Practical
// Hash-based Owen Scrambling", with Vegdahl's 2021 improved hash, seeded per voxel and per dimension
// from the voxel key). Ray j of a voxel is point j of the sequence:
//   dims 0-2 -> origin offset per axis x = U[-1/2,1/2] + 0.6 g (g: N(0,1) truncated at 3, in voxel
//               sizes) by the inverse CDF of that sum's distribution, so a single stratified number
//               per axis covers the cube-plus-Gaussian of Algorithm 1;
//   dims 3, 4 -> direction: z = 1 - 2u3, phi = 2 pi u4 (uniform on the sphere).
// (Measured in tests/unit/test_voxel_sobol.cpp: 128 such rays give a lower RMS Pocc error than 200
// random rays on oak_medium; the gain grows with the ray count, ~2.7x lower RMS at 256 rays on a plane.)
// The Gaussian part is tabulated as a piecewise-constant pdf on bins of width 1/kBinsPerVoxel; the
// offset pdf is then *exactly* box ⊗ (that pdf) (piecewise linear, CDF piecewise quadratic, inverted
// in closed form per segment), so Σ_i D_i is exactly constant (Sec. 5.3: the convolution of the cube
// with any pdf keeps the artifact-free property) and the estimator stays unbiased: an Owen-scrambled
// point is uniform in [0,1)^5, so every ray has the marginal distribution of Algorithm 1.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace lodgraph::voxel::qmc {

inline uint32_t reverseBits(uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  x = ((x >> 8) & 0x00FF00FFu) | ((x & 0x00FF00FFu) << 8);
  return (x >> 16) | (x << 16);
}

// Owen scrambling of a 32-bit fixed-point coordinate (nested uniform scramble: bit k is flipped by a
// hash of the bits above it). Vegdahl's hash on the bit-reversed value.
inline uint32_t owenScramble(uint32_t x, uint32_t seed) {
  x = reverseBits(x);
  x ^= x * 0x3d20adeau;
  x += seed;
  x *= (seed >> 16) | 1u;
  x ^= x * 0x05526c56u;
  x ^= x * 0x53a22864u;
  return reverseBits(x);
}

constexpr int kSobolDims = 5;

// Sobol direction numbers (32 bits) for dimensions 0..4: dimension 0 is the van der Corput sequence,
// 1..4 are Joe & Kuo's new-joe-kuo-6.21201 rows d = 2..5 (s, a, m_i) = (1,0,{1}), (2,1,{1,3}),
// (3,1,{1,3,1}), (3,2,{1,1,1}).
struct SobolMatrices {
  uint32_t v[kSobolDims][32];
  SobolMatrices() {
    for (int k = 0; k < 32; ++k) v[0][k] = 1u << (31 - k);
    struct Row {
      int s;
      uint32_t a;
      uint32_t m[3];
    };
    const Row rows[4] = {{1, 0, {1, 0, 0}}, {2, 1, {1, 3, 0}}, {3, 1, {1, 3, 1}}, {3, 2, {1, 1, 1}}};
    for (int d = 1; d < kSobolDims; ++d) {
      const Row& r = rows[d - 1];
      uint32_t* V = v[d];
      for (int i = 0; i < r.s; ++i) V[i] = r.m[i] << (31 - i);
      for (int i = r.s; i < 32; ++i) {
        uint32_t x = V[i - r.s] ^ (V[i - r.s] >> r.s);
        for (int k = 1; k < r.s; ++k)
          if ((r.a >> (r.s - 1 - k)) & 1u) x ^= V[i - k];
        V[i] = x;
      }
    }
  }
};
inline const SobolMatrices& sobolMatrices() {
  static const SobolMatrices m;
  return m;
}

// Unscrambled Sobol coordinate `dim` of point `index` (32-bit fixed point).
inline uint32_t sobol(uint32_t index, int dim) {
  const uint32_t* V = sobolMatrices().v[dim];
  uint32_t x = 0;
  for (int k = 0; index; index >>= 1, ++k)
    if (index & 1u) x ^= V[k];
  return x;
}

// Inverse CDF of x = U[-1/2, 1/2] + sigma·g, g ~ N(0,1) truncated to [-T, T] and discretised as a
// piecewise-constant pdf on bins of width 1/kBinsPerVoxel (x in voxel sizes). See the file comment.
class CubeGaussInverseCdf {
 public:
  static constexpr int kBinsPerVoxel = 200;  // even, and sigma·T·kBinsPerVoxel integral
  CubeGaussInverseCdf(double sigma, double trunc);
  // u in [0,1) -> offset in [-(1/2 + sigma T), 1/2 + sigma T].
  double operator()(double u) const;
  double halfWidth() const { return half_; }
  // The exact pdf of the sampled offset (for tests).
  double pdf(double x) const;

 private:
  double h_ = 0, half_ = 0;
  int nseg_ = 0;
  std::vector<double> p_;  // pdf at the knots x_k = -half + k h, k = 0..nseg
  std::vector<double> P_;  // CDF at the knots
  std::vector<uint32_t> guide_;  // guide table: first segment for u in [i/G, (i+1)/G)
};

}  // namespace lodgraph::voxel::qmc
