// Quasi-random ray sampling per voxel (paper Sec. 5.3, Algorithm 1): the exact inverse CDF of the
// cube-plus-Gaussian origin offset. See qmc.hpp.
#include "voxel/qmc.hpp"

#include <algorithm>
#include <cmath>

namespace lodgraph::voxel::qmc {

CubeGaussInverseCdf::CubeGaussInverseCdf(double sigma, double trunc) {
  const int M = kBinsPerVoxel;
  h_ = 1.0 / M;
  const int nb = int(std::lround(2 * sigma * trunc * M));  // Gaussian bins over [-sigma T, sigma T]
  if (nb == 0) {  // sigma = 0 (below half a bin): the plain cube pdf, uniform on [-1/2, 1/2]
    nseg_ = M;
    half_ = 0.5;
    p_.assign(nseg_ + 1, 1.0);
    P_.resize(nseg_ + 1);
    for (int k = 0; k <= nseg_; ++k) P_[k] = double(k) / nseg_;
    guide_.resize(2048);
    for (int i = 0; i < 2048; ++i) guide_[i] = uint32_t(std::min(nseg_ - 1, (i * nseg_) / 2048));
    return;
  }
  const double y0 = -0.5 * nb * h_;
  auto Phi = [&](double y) { return 0.5 * std::erfc(-y / (sigma * std::sqrt(2.0))); };
  // Q[m]: CDF of the piecewise-constant Gaussian at y0 + m h.
  std::vector<double> Q(nb + 1);
  for (int m = 0; m <= nb; ++m) Q[m] = Phi(y0 + m * h_);
  const double q0 = Q[0], qs = Q[nb] - Q[0];
  for (double& q : Q) q = (q - q0) / qs;
  Q[0] = 0;
  Q[nb] = 1;
  auto Qc = [&](int m) { return m <= 0 ? 0.0 : m >= nb ? 1.0 : Q[m]; };
  // Offset pdf p(x) = Q(x + 1/2) - Q(x - 1/2) (box of width 1 convolved), piecewise linear with knots
  // every h on [-(1/2 + sigma T), 1/2 + sigma T].
  nseg_ = nb + M;
  half_ = 0.5 * nseg_ * h_;
  p_.resize(nseg_ + 1);
  P_.resize(nseg_ + 1);
  for (int k = 0; k <= nseg_; ++k) p_[k] = Qc(k) - Qc(k - M);
  P_[0] = 0;
  for (int k = 0; k < nseg_; ++k) P_[k + 1] = P_[k] + 0.5 * h_ * (p_[k] + p_[k + 1]);
  const double tot = P_[nseg_];  // = 1 up to rounding (the pdf integrates to the box's 1 x Q's 1)
  for (double& v : p_) v /= tot;
  for (double& v : P_) v /= tot;
  P_[nseg_] = 1.0;
  const int G = 2048;
  guide_.resize(G);
  int k = 0;
  for (int i = 0; i < G; ++i) {
    double u = double(i) / G;
    while (k < nseg_ - 1 && P_[k + 1] <= u) ++k;
    guide_[i] = uint32_t(k);
  }
}

double CubeGaussInverseCdf::operator()(double u) const {
  int k = int(guide_[std::min<size_t>(guide_.size() - 1, size_t(u * double(guide_.size())))]);
  while (k < nseg_ - 1 && P_[k + 1] <= u) ++k;
  // On segment k: P(x_k + t) = P_k + p_k t + (p_{k+1} - p_k) t^2 / (2h); solve for t in [0, h]
  // (stable root: the discriminant is p(t)^2 >= 0).
  const double du = u - P_[k], b = p_[k], a = (p_[k + 1] - p_[k]) / (2 * h_);
  const double disc = std::max(0.0, b * b + 4 * a * du);
  const double den = b + std::sqrt(disc);
  double t = den > 0 ? 2 * du / den : 0.0;
  t = std::clamp(t, 0.0, h_);
  return -half_ + k * h_ + t;
}

double CubeGaussInverseCdf::pdf(double x) const {
  double f = (x + half_) / h_;
  if (!(f >= 0) || f >= nseg_) return 0.0;
  int k = int(f);
  double w = f - k;
  return p_[k] + w * (p_[k + 1] - p_[k]);
}

}  // namespace lodgraph::voxel::qmc
