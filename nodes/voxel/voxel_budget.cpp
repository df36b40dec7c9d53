// Candidate-voxel upper bound for Voxelize's max_voxels limit (paper Sec. 5.3 candidate set; issue #9).
#include "voxel/voxel_budget.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lodgraph::voxel {

double candidateVoxelUpperBound(const TriangleSoup& soup, double r, const std::array<double, 3>& origin, Sampling s,
                                double sigma) {
  const double inf = std::numeric_limits<double>::infinity();
  if (!(r > 0) || !std::isfinite(r)) return inf;
  const int dil = candidateDilation(s, sigma);
  const double grow = double(dil) + 1.0 + 1e-6;  // voxels: dilation + a half cell on each side (+ the overlap test's slack)
  const double rho = std::sqrt(3.0) * grow;
  double sum = 0;
  double glo[3] = {inf, inf, inf}, ghi[3] = {-inf, -inf, -inf};
  bool any = false;
  for (size_t t = 0; t < soup.triangles.size(); ++t) {
    if (!mayHit(soup, t)) continue;  // never hit: not enumerated
    double p[3][3];
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) {
        p[k][a] = (double(soup.positions[soup.triangles[t][k]][a]) - origin[a]) / r;
        if (!std::isfinite(p[k][a])) return inf;
      }
    any = true;
    double box = 1, cells = 1;
    for (int a = 0; a < 3; ++a) {
      double mn = std::min({p[0][a], p[1][a], p[2][a]}), mx = std::max({p[0][a], p[1][a], p[2][a]});
      glo[a] = std::min(glo[a], mn);
      ghi[a] = std::max(ghi[a], mx);
      cells *= std::floor(mx) - std::floor(mn) + 1;
      box *= (std::floor(mx) - std::floor(mn) + 1) + 2.0 * dil;  // the cell box, dilated: an exact count bound
    }
    double bound = box;
    if (cells > 8) {  // large triangles: only the cells the triangle overlaps are enumerated
      double e1[3], e2[3], e3[3];
      for (int a = 0; a < 3; ++a) {
        e1[a] = p[1][a] - p[0][a];
        e2[a] = p[2][a] - p[0][a];
        e3[a] = p[2][a] - p[1][a];
      }
      double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2], cz = e1[0] * e2[1] - e1[1] * e2[0];
      double area = 0.5 * std::sqrt(cx * cx + cy * cy + cz * cz);
      auto len = [](const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
      double perim = len(e1) + len(e2) + len(e3);
      double steiner = 2 * rho * area + 0.5 * M_PI * rho * rho * perim + 4.0 / 3.0 * M_PI * rho * rho * rho;
      bound = std::min(bound, steiner);
    }
    sum += bound;
  }
  if (!any) return 0;
  double global = 1;
  for (int a = 0; a < 3; ++a) global *= (std::floor(ghi[a]) - std::floor(glo[a]) + 1) + 2.0 * dil;
  return std::min(sum, global);
}

}  // namespace lodgraph::voxel
