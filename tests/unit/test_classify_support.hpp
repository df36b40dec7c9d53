// Analytic mesh builders for the macro-surface analysis tests and benchmarks (no gtest dependency).
#pragma once
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <vector>

#include "lodgraph/data/mesh.hpp"

namespace lodgraph::classify_test {

using V3 = OpenMesh::Vec3d;
using VH = TriMesh::VertexHandle;

// Indexed triangle list, converted to a Mesh at the end (so tests can permute it).
struct Tris {
  std::vector<V3> p;
  std::vector<std::array<int, 3>> t;
  int add(const V3& v) {
    p.push_back(v);
    return int(p.size()) - 1;
  }
  void tri(int a, int b, int c) { t.push_back({a, b, c}); }
  void append(const Tris& o) {
    int base = int(p.size());
    p.insert(p.end(), o.p.begin(), o.p.end());
    for (auto f : o.t) t.push_back({f[0] + base, f[1] + base, f[2] + base});
  }
};

inline Mesh toMesh(const Tris& s) {
  Mesh m;
  std::vector<VH> vh;
  vh.reserve(s.p.size());
  for (auto& q : s.p) vh.push_back(m.editOm().add_vertex(q));
  for (auto& f : s.t) m.addTriangle(vh[f[0]], vh[f[1]], vh[f[2]]);
  return m;
}

// Rectangular grid on z = h(x, y) over [x0,x1]×[y0,y1] with nx×ny quads (alternating diagonals).
inline Tris gridSurface(double x0, double x1, double y0, double y1, int nx, int ny,
                        const std::function<double(double, double)>& h = nullptr,
                        const std::function<bool(double, double)>& keepFace = nullptr) {
  Tris s;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      double x = x0 + (x1 - x0) * i / nx, y = y0 + (y1 - y0) * j / ny;
      s.add(V3(x, y, h ? h(x, y) : 0.0));
    }
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  auto keep = [&](int a, int b, int c) {
    if (!keepFace) return true;
    V3 g = (s.p[a] + s.p[b] + s.p[c]) / 3.0;
    return keepFace(g[0], g[1]);
  };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if ((i + j) % 2 == 0) {
        if (keep(a, b, c)) s.tri(a, b, c);
        if (keep(a, c, d)) s.tri(a, c, d);
      } else {
        if (keep(a, b, d)) s.tri(a, b, d);
        if (keep(b, c, d)) s.tri(b, c, d);
      }
    }
  // Drop unreferenced vertices (holes).
  std::vector<int> used(s.p.size(), -1);
  Tris o;
  for (auto& f : s.t) {
    std::array<int, 3> g;
    for (int k = 0; k < 3; ++k) {
      if (used[f[k]] < 0) used[f[k]] = o.add(s.p[f[k]]);
      g[k] = used[f[k]];
    }
    o.t.push_back(g);
  }
  return o;
}

// Polar heightfield z = h(ρ) around the origin: rings at the given radii (first > 0), `seg` segments.
inline Tris polarSurface(const std::vector<double>& radii, int seg, const std::function<double(double)>& h) {
  Tris s;
  int c = s.add(V3(0, 0, h(0)));
  for (size_t ring = 0; ring < radii.size(); ++ring)
    for (int k = 0; k < seg; ++k) {
      const double rr = radii[ring];
      double a = 2 * M_PI * k / seg + double(ring % 2) * M_PI / seg;  // odd rings rotated by half a segment
      s.add(V3(rr * std::cos(a), rr * std::sin(a), h(rr)));
    }
  auto id = [&](int ring, int k) { return 1 + ring * seg + ((k % seg) + seg) % seg; };
  for (int k = 0; k < seg; ++k) s.tri(c, id(0, k), id(0, k + 1));
  for (int ring = 0; ring + 1 < int(radii.size()); ++ring) {
    for (int k = 0; k < seg; ++k) {
      if (ring % 2 == 0) {  // outer vertex k sits between inner vertices k and k+1
        s.tri(id(ring, k), id(ring + 1, k), id(ring, k + 1));
        s.tri(id(ring, k + 1), id(ring + 1, k), id(ring + 1, k + 1));
      } else {  // inner vertex k sits between outer vertices k and k+1
        s.tri(id(ring, k), id(ring + 1, k), id(ring + 1, k + 1));
        s.tri(id(ring, k), id(ring + 1, k + 1), id(ring, k + 1));
      }
    }
  }
  return s;
}

// Icosphere of radius R (subdiv ≥ 0 midpoint subdivisions of an icosahedron).
inline Tris icosphere(double R, int subdiv, V3 center = V3(0, 0, 0)) {
  const double g = (1 + std::sqrt(5.0)) / 2;
  std::vector<V3> p = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                       {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& q : p) q.normalize();
  for (int s = 0; s < subdiv; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto m = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      p.push_back(((p[a] + p[b]) * 0.5).normalized());
      return mid[key] = int(p.size()) - 1;
    };
    std::vector<std::array<int, 3>> nf;
    for (auto& t : f) {
      int a = m(t[0], t[1]), b = m(t[1], t[2]), c = m(t[2], t[0]);
      nf.push_back({t[0], a, c});
      nf.push_back({t[1], b, a});
      nf.push_back({t[2], c, b});
      nf.push_back({a, b, c});
    }
    f = nf;
  }
  Tris s;
  for (auto& q : p) s.add(center + q * R);
  s.t = f;
  return s;
}

// Open cylinder (no caps) of radius rho along z in [0, len], `seg` segments, `rings` rings of quads.
inline Tris cylinder(double rho, double len, int seg, int rings) {
  Tris s;
  for (int j = 0; j <= rings; ++j)
    for (int k = 0; k < seg; ++k) {
      double a = 2 * M_PI * (k + 0.5 * (j % 2)) / seg;
      s.add(V3(rho * std::cos(a), rho * std::sin(a), len * j / rings));
    }
  auto id = [&](int j, int k) { return j * seg + ((k % seg) + seg) % seg; };
  for (int j = 0; j < rings; ++j)
    for (int k = 0; k < seg; ++k) {
      if (j % 2 == 0) {
        s.tri(id(j, k), id(j, k + 1), id(j + 1, k));
        s.tri(id(j, k + 1), id(j + 1, k + 1), id(j + 1, k));
      } else {
        s.tri(id(j, k), id(j + 1, k + 1), id(j + 1, k));
        s.tri(id(j, k), id(j, k + 1), id(j + 1, k + 1));
      }
    }
  return s;
}

// Random permutation of vertex order, face order and each face's corner rotation.
struct Permuted {
  Tris tris;
  std::vector<int> faceOf;  // faceOf[newFace] = original face
};
inline Permuted permute(const Tris& s, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<int> vperm(s.p.size()), fperm(s.t.size());
  for (size_t i = 0; i < vperm.size(); ++i) vperm[i] = int(i);
  for (size_t i = 0; i < fperm.size(); ++i) fperm[i] = int(i);
  std::shuffle(vperm.begin(), vperm.end(), rng);  // vperm[old] = new
  std::shuffle(fperm.begin(), fperm.end(), rng);  // fperm[new] = old
  Permuted o;
  o.tris.p.resize(s.p.size());
  for (size_t i = 0; i < s.p.size(); ++i) o.tris.p[vperm[i]] = s.p[i];
  for (int nf : fperm) {
    auto f = s.t[nf];
    int rot = int(rng() % 3);
    o.tris.t.push_back({vperm[f[rot]], vperm[f[(rot + 1) % 3]], vperm[f[(rot + 2) % 3]]});
  }
  o.faceOf = fperm;
  return o;
}

inline V3 centroid(const Tris& s, int f) { return (s.p[s.t[f][0]] + s.p[s.t[f][1]] + s.p[s.t[f][2]]) / 3.0; }

}  // namespace lodgraph::classify_test
