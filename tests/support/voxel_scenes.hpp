// Shared scenes and oracles of the voxelizer tests (test_voxelize, test_voxel_sobol).
#pragma once
#include <algorithm>
#include <cmath>

#include "voxel/ray_voxelizer.hpp"

namespace lodgraph::test {

// An axis-aligned square [x0,x1]×[y0,y1] at height z as a two-triangle soup.
inline voxel::TriangleSoup planeSoup(double x0, double x1, double y0, double y1, double z, float coverage = 1.f) {
  voxel::TriangleSoup s;
  s.positions = {{float(x0), float(y0), float(z)}, {float(x1), float(y0), float(z)}, {float(x1), float(y1), float(z)},
                 {float(x0), float(y1), float(z)}};
  s.triangles = {{0, 1, 2}, {0, 2, 3}};
  s.faceIds = {0, 1};
  s.coverage = {coverage, coverage};
  s.faceCount = 2;
  return s;
}

// Σ Pocc over the voxels of a record (the total optical mass of Fig. 11).
inline double totalMass(const VoxelHits& h) {
  double m = 0;
  for (size_t v = 0; v < h.voxelCount(); ++v) m += double(h.hits[v]) / h.rays[v];
  return m;
}

// Independent numerical integral of Algorithm 1 for an infinite plane at signed distance d (in voxel
// sizes, r = 1) from the voxel centre, with the true truncated Gaussian: origin offset along the normal
// o = U(-1/2, 1/2) + 0.6·g with g a standard normal truncated at 3; a uniform direction of length 1
// crosses the plane at distance h with probability max(0, 1 - |h|) / 2.
inline double expectedPoccPlane(double d) {
  const int nu = 400, ng = 1200;
  double sum = 0, wsum = 0;
  for (int i = 0; i < ng; ++i) {
    double g = -3 + (i + 0.5) * 6.0 / ng, wg = std::exp(-0.5 * g * g);
    for (int j = 0; j < nu; ++j) {
      double u = -0.5 + (j + 0.5) / nu;
      sum += wg * std::max(0.0, 1 - std::abs(d - (u + 0.6 * g))) / 2;
    }
    wsum += wg * nu;
  }
  return sum / wsum;
}

}  // namespace lodgraph::test
