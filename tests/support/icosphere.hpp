// Unit icosphere by midpoint subdivision, shared by tests and benchmarks.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <vector>

#include <OpenMesh/Core/Geometry/VectorT.hh>

namespace lodgraph::test {

// Points on the unit sphere and triangles (counter-clockwise seen from outside); 20 * 4^levels faces.
inline void icosphere(int levels, std::vector<OpenMesh::Vec3d>& pts, std::vector<std::array<int, 3>>& tris) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  pts = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  tris = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9},  {5, 11, 4},
          {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6},  {3, 6, 8},
          {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : pts) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      pts.push_back((pts[a] + pts[b]).normalized());
      return mid[key] = int(pts.size()) - 1;
    };
    std::vector<std::array<int, 3>> nt;
    for (auto& f : tris) {
      int a = midpoint(f[0], f[1]), b = midpoint(f[1], f[2]), c = midpoint(f[2], f[0]);
      nt.push_back({f[0], a, c}), nt.push_back({f[1], b, a}), nt.push_back({f[2], c, b}), nt.push_back({a, b, c});
    }
    tris.swap(nt);
  }
}

}  // namespace lodgraph::test
