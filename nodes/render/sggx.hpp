// SGGX microflake distribution helpers (Heitz, Dupuy, Crassin, Dachsbacher 2015, "The SGGX
// microflake distribution"), used by the renderer (Loubet & Neyret 2017, Sec. 6.3: diffuse and
// specular SGGX phase functions, SGGX matrices as per-triangle NDFs). S in Mitsuba 3 order
// Sxx, Syy, Szz, Sxy, Sxz, Syz.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>

namespace lodgraph::render {

using S6 = std::array<double, 6>;

inline double sggxQuad(const S6& S, const double* a, const double* b) {
  return a[0] * b[0] * S[0] + a[1] * b[1] * S[1] + a[2] * b[2] * S[2] + (a[0] * b[1] + a[1] * b[0]) * S[3] +
         (a[0] * b[2] + a[2] * b[0]) * S[4] + (a[1] * b[2] + a[2] * b[1]) * S[5];
}

// Projected area σ(ω) = sqrt(ωᵀ S ω) (|ω| = 1).
inline double sggxSigma(const S6& S, const double* w) { return std::sqrt(std::max(0.0, sggxQuad(S, w, w))); }

// D(m) = 1 / (π sqrt(det S) (mᵀ S⁻¹ m)²); S is regularised by +1e-7·tr(S)·I when near singular.
inline double sggxD(S6 S, const double* m) {
  double tr = S[0] + S[1] + S[2];
  if (!(tr > 0)) return 0.0;
  auto det = [&] {
    return S[0] * (S[1] * S[2] - S[5] * S[5]) - S[3] * (S[3] * S[2] - S[5] * S[4]) + S[4] * (S[3] * S[5] - S[1] * S[4]);
  };
  double d = det();
  const double eps = 1e-7 * tr;
  if (!(d > eps * eps * eps)) {
    for (int i = 0; i < 3; ++i) S[i] += eps;
    d = det();
    if (!(d > 0)) return 0.0;
  }
  // m^T adj(S) m / det = m^T S^-1 m
  const double a00 = S[1] * S[2] - S[5] * S[5], a11 = S[0] * S[2] - S[4] * S[4], a22 = S[0] * S[1] - S[3] * S[3];
  const double a01 = S[4] * S[5] - S[3] * S[2], a02 = S[3] * S[5] - S[4] * S[1], a12 = S[3] * S[4] - S[0] * S[5];
  const double q = (m[0] * m[0] * a00 + m[1] * m[1] * a11 + m[2] * m[2] * a22 +
                    2 * (m[0] * m[1] * a01 + m[0] * m[2] * a02 + m[1] * m[2] * a12)) / d;
  if (!(q > 0)) return 0.0;
  return 1.0 / (M_PI * std::sqrt(d) * q * q);
}

inline void orthoBasis(const double* n, double* t, double* b) {
  // Duff et al. 2017 branchless ONB.
  const double s = std::copysign(1.0, n[2]);
  const double a = -1.0 / (s + n[2]);
  const double c = n[0] * n[1] * a;
  t[0] = 1.0 + s * n[0] * n[0] * a; t[1] = s * c; t[2] = -s * n[0];
  b[0] = c; b[1] = s + n[1] * n[1] * a; b[2] = -n[1];
}

// Samples a normal visible from wi (pdf ∝ max(0, wi·m) D(m)), Heitz et al. 2015 Sec. 4 / their
// supplemental code. u1, u2 in [0,1). Writes m (unit).
inline void sggxSampleVisibleNormal(const S6& S, const double* wi, double u1, double u2, double* m) {
  const double r = std::sqrt(u1), phi = 2.0 * M_PI * u2;
  const double u = r * std::cos(phi), v = r * std::sin(phi);
  const double w = std::sqrt(std::max(0.0, 1.0 - u * u - v * v));
  double wk[3], wj[3];
  orthoBasis(wi, wk, wj);
  const double Skk = sggxQuad(S, wk, wk), Sjj = sggxQuad(S, wj, wj), Sii = sggxQuad(S, wi, wi);
  const double Skj = sggxQuad(S, wk, wj), Ski = sggxQuad(S, wk, wi), Sji = sggxQuad(S, wj, wi);
  const double sqrtDet = std::sqrt(std::abs(Skk * Sjj * Sii - Skj * Skj * Sii - Ski * Ski * Sjj - Sji * Sji * Skk +
                                            2.0 * Skj * Ski * Sji));
  const double invSqrtSii = 1.0 / std::sqrt(std::max(Sii, 1e-300));
  const double tmp = std::sqrt(std::max(Sjj * Sii - Sji * Sji, 1e-300));
  const double Mk[3] = {sqrtDet / tmp, 0.0, 0.0};
  const double Mj[3] = {-invSqrtSii * (Ski * Sji - Skj * Sii) / tmp, invSqrtSii * tmp, 0.0};
  const double Mi[3] = {invSqrtSii * Ski, invSqrtSii * Sji, invSqrtSii * Sii};
  double x[3];
  for (int c = 0; c < 3; ++c) x[c] = u * Mk[c] + v * Mj[c] + w * Mi[c];
  const double len = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  if (!(len > 0)) {
    for (int c = 0; c < 3; ++c) m[c] = wi[c];
    return;
  }
  for (int c = 0; c < 3; ++c) m[c] = (x[0] * wk[c] + x[1] * wj[c] + x[2] * wi[c]) / len;
}

}  // namespace lodgraph::render
