// Macro-surface analysis (Loubet & Neyret 2017, Sec. 3.1 + Appendix A) on analytic meshes with
// known answers: closed-form component counts of I, step-2 removals, invariance properties.
#include <cstdio>
#include <cmath>
#include <map>
#include <set>

#include <tbb/task_arena.h>

#include "classify/MacroSurfaces.hpp"
#include "lodgraph/error.hpp"
#include "test_classify_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::classify;
using namespace lodgraph::classify_test;

namespace {

Interrupter gIntr;

ClassifyResult run(const Tris& s, double r) {
  Mesh m = toMesh(s);
  EXPECT_EQ(m.faceCount(), s.t.size()) << "builder produced faces OpenMesh refused";
  return classifyMacroSurfaces(m, r, gIntr);
}

int countAt(const Tris& s, V3 x, double r) {
  Mesh m = toMesh(s);
  MacroTopology t = buildMacroTopology(m);
  // Face containing x: nearest barycenter among faces whose plane contains x (tests pass x on a face).
  int best = -1;
  double bd = 1e300;
  for (int f = 0; f < int(s.t.size()); ++f) {
    V3 a = s.p[s.t[f][0]], b = s.p[s.t[f][1]], c = s.p[s.t[f][2]];
    // barycentric containment in the triangle's plane
    V3 n = OpenMesh::cross(b - a, c - a);
    double A = n.norm();
    if (A == 0) continue;
    double d = std::abs(OpenMesh::dot(x - a, n)) / A;
    V3 xp = x - n * (OpenMesh::dot(x - a, n) / (A * A));
    double u = OpenMesh::dot(OpenMesh::cross(b - xp, c - xp), n) / (A * A);
    double v = OpenMesh::dot(OpenMesh::cross(c - xp, a - xp), n) / (A * A);
    double w = 1 - u - v;
    if (u < -1e-9 || v < -1e-9 || w < -1e-9) continue;
    if (d < bd) {
      bd = d;
      best = f;
    }
  }
  EXPECT_GE(best, 0) << "x not on the mesh";
  EXPECT_LT(bd, 1e-9);
  ClassifyScratch sc;
  return componentsOfI(t, best, x, r, sc).components;
}

// Independent oracle for a flat convex rectangle [x0,x1]×[y0,y1] (M ∩ B is convex, hence connected):
// the number of components of I is the number of maximal runs of circle points inside the
// rectangle, counted on a fine angular sampling. Returns -1 when x is within `margin` of a
// tangency (a side or corner at distance ≈ r), where sampling cannot decide.
int rectangleOracle(double x0, double x1, double y0, double y1, V3 x, double r, double margin = 5e-3) {
  const double ds[4] = {x[0] - x0, x1 - x[0], x[1] - y0, y1 - x[1]};
  for (double d : ds)
    if (std::abs(d - r) < margin) return -1;
  for (double cx : {x0, x1})
    for (double cy : {y0, y1})
      if (std::abs(std::hypot(cx - x[0], cy - x[1]) - r) < margin) return -1;
  const int n = 4096;
  std::vector<char> in(n);
  int count = 0;
  for (int i = 0; i < n; ++i) {
    double a = 2 * M_PI * i / n, px = x[0] + r * std::cos(a), py = x[1] + r * std::sin(a);
    in[i] = px >= x0 && px <= x1 && py >= y0 && py <= y1;
    count += in[i];
  }
  if (count == 0) return 0;
  if (count == n) return 1;
  int runs = 0;
  for (int i = 0; i < n; ++i) runs += in[i] && !in[(i + n - 1) % n];
  return runs;
}

}  // namespace

// ---- Independent oracles for the number of components of I --------------------------------------

TEST(ClassifyComponents, FlatPlaneIsOneEverywhereAwayFromBoundary) {
  // Integer grid: many vertices lie exactly on S and edges are tangent to it (x on grid points,
  // integer r): the symbolic perturbation must still give exactly one component.
  Tris plane = gridSurface(-10, 10, -10, 10, 20, 20);
  Mesh m = toMesh(plane);
  MacroTopology t = buildMacroTopology(m);
  ClassifyScratch sc;
  int checked = 0;
  for (int f = 0; f < int(plane.t.size()); ++f) {
    for (int corner = 0; corner < 3; ++corner) {
      V3 x = plane.p[plane.t[f][corner]];
      for (double r : {1.0, 2.0, std::sqrt(2.0), 2.5, 3.0, std::sqrt(5.0)}) {
        if (std::max(std::abs(x[0]), std::abs(x[1])) + r >= 10) continue;
        EXPECT_EQ(componentsOfI(t, f, x, r, sc).components, 1) << "face " << f << " x " << x << " r " << r;
        ++checked;
      }
    }
    V3 g = centroid(plane, f);
    for (double r : {0.1, 0.7, 1.0, 3.3})
      if (std::max(std::abs(g[0]), std::abs(g[1])) + r < 10) {
        EXPECT_EQ(componentsOfI(t, f, g, r, sc).components, 1);
        ++checked;
      }
  }
  EXPECT_GT(checked, 5000);
}

TEST(ClassifyComponents, ConvexPlanePatchNearBoundaryIsStillOneArc) {
  // The outer boundary of a convex patch cuts the circle into one arc (even in a corner).
  Tris plane = gridSurface(0, 4, 0, 4, 8, 8);
  EXPECT_EQ(countAt(plane, V3(0.05, 2.0, 0), 1.0), 1);
  EXPECT_EQ(countAt(plane, V3(0.1, 0.1, 0), 1.0), 1);
  EXPECT_EQ(countAt(plane, V3(2.0, 2.0, 0), 1.5), 1);
  // Ball bigger than the whole patch: I empty.
  EXPECT_EQ(countAt(plane, V3(2.0, 2.0, 0), 3.0), 0);
}

TEST(ClassifyComponents, SingleTriangleLargerThanBallIsAClosedLoop) {
  Tris s;
  s.add(V3(0, 0, 0));
  s.add(V3(10, 0, 0));
  s.add(V3(0, 10, 0));
  s.tri(0, 1, 2);
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 1.0), 1);   // circle strictly inside the triangle
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 2.0), 1);   // still inside (distance to hypotenuse 2.83)
}

TEST(ClassifyComponents, TriangleCutsGiveOneComponentPerArc) {
  Tris s;
  s.add(V3(0, 0, 0));
  s.add(V3(10, 0, 0));
  s.add(V3(0, 10, 0));
  s.tri(0, 1, 2);
  // x = (3,3): distances to the legs are 3, to the hypotenuse 4/sqrt2 = 2.83; vertices at 4.24,
  // 7.6, 7.6. For 3 < r < 4.24 the circle leaves the triangle through all three sides: 3 arcs.
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 3.5), 3);
  // 2.83 < r < 3: only the hypotenuse cuts: 1 arc.
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 2.9), 1);
  // 4.24 < r < 7.6: vertex (0,0) inside; circle crosses each leg once and the hypotenuse twice: 2 arcs.
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 5.0), 2);
  // r > 7.6: the whole triangle is inside B: I empty.
  EXPECT_EQ(countAt(s, V3(3, 3, 0), 8.0), 0);
}

TEST(ClassifyComponents, TwoTrianglesGlueArcsAcrossTheSharedEdge) {
  Tris s;
  s.add(V3(0, 0, 0));
  s.add(V3(10, 0, 0));
  s.add(V3(10, 10, 0));
  s.add(V3(0, 10, 0));
  s.tri(0, 1, 2);
  s.tri(0, 2, 3);
  // Circle around the square's centre crosses the diagonal twice: two arcs glued -> 1 loop.
  EXPECT_EQ(countAt(s, V3(5.2, 4.9, 0), 2.0), 1);
  EXPECT_EQ(countAt(s, V3(4.9, 5.2, 0), 2.0), 1);
  // Circle cut by the square's sides only on one side: one arc.
  EXPECT_EQ(countAt(s, V3(5.0, 1.0, 0), 2.0), 1);
  // All four sides cut (distance 5 < 5.5), corners outside (7.07): 4 arcs.
  EXPECT_EQ(countAt(s, V3(5.0, 5.0, 0), 5.5), 4);
}

TEST(ClassifyComponents, LongThinCylinderHasExactlyTwo) {
  const double r = 1.0;
  for (double rho : {0.05, 0.2, 0.45}) {  // ρ < r/2: the far side of the tube is outside B
    Tris c = cylinder(rho, 12.0, 10, 120);
    Mesh m = toMesh(c);
    MacroTopology t = buildMacroTopology(m);
    ClassifyScratch sc;
    for (int f = 0; f < int(c.t.size()); ++f) {
      V3 g = centroid(c, f);
      if (g[2] < 1.5 || g[2] > 10.5) continue;  // away from the open ends
      EXPECT_EQ(componentsOfI(t, f, faceBarycenter(t, f), r, sc).components, 2) << "rho " << rho << " face " << f;
    }
  }
}

TEST(ClassifyComponents, SphereOneAboveRadiusZeroBelowHalf) {
  const double r = 1.0;
  for (double R : {1.2, 3.0, 10.0}) {
    Tris s = icosphere(R, 3);
    Mesh m = toMesh(s);
    MacroTopology t = buildMacroTopology(m);
    ClassifyScratch sc;
    for (int f = 0; f < int(s.t.size()); f += 7) EXPECT_EQ(componentsOfI(t, f, faceBarycenter(t, f), r, sc).components, 1);
  }
  for (double R : {0.2, 0.45}) {
    Tris s = icosphere(R, 3);
    Mesh m = toMesh(s);
    MacroTopology t = buildMacroTopology(m);
    ClassifyScratch sc;
    for (int f = 0; f < int(s.t.size()); ++f) EXPECT_EQ(componentsOfI(t, f, faceBarycenter(t, f), r, sc).components, 0);
  }
}

TEST(ClassifyComponents, OnlyTheComponentConnectedInsideTheBallCounts) {
  // Two parallel planes 0.5 apart, not connected: the far plane's circle is not part of I.
  Tris a = gridSurface(-5, 5, -5, 5, 10, 10);
  Tris b = gridSurface(-5, 5, -5, 5, 10, 10, [](double, double) { return 0.5; });
  a.append(b);
  EXPECT_EQ(countAt(a, V3(0.3, 0.2, 0), 2.0), 1);
  // Joined by a wall along x = 4 (a folded sheet, inside B): the lower and upper arcs are cut by
  // the fold line, and the wall's two cut segments join their endpoints: one closed curve.
  Tris lower = gridSurface(-5, 4, -5, 5, 18, 20), upper = gridSurface(-5, 4, -5, 5, 18, 20, [](double, double) { return 0.5; });
  Tris wall;
  for (int j = 0; j <= 20; ++j) {
    wall.add(V3(4, -5 + 0.5 * j, 0));
    wall.add(V3(4, -5 + 0.5 * j, 0.5));
  }
  for (int j = 0; j < 20; ++j) {
    wall.tri(2 * j, 2 * j + 1, 2 * j + 2);
    wall.tri(2 * j + 1, 2 * j + 3, 2 * j + 2);
  }
  for (auto& f : upper.t) std::swap(f[1], f[2]);  // the fold reverses the upper sheet's orientation
  // Weld: rebuild as one vertex set by matching positions.
  Tris joined;
  std::map<std::array<double, 3>, int> idx;
  auto vid = [&](const V3& p) {
    std::array<double, 3> k{p[0], p[1], p[2]};
    auto it = idx.find(k);
    if (it != idx.end()) return it->second;
    return idx[k] = joined.add(p);
  };
  for (const Tris* part : {&lower, &upper, &wall})
    for (auto& f : part->t) joined.tri(vid(part->p[f[0]]), vid(part->p[f[1]]), vid(part->p[f[2]]));
  Mesh jm = toMesh(joined);
  ASSERT_EQ(jm.faceCount(), joined.t.size());
  EXPECT_EQ(countAt(joined, V3(3.3, 0.1, 0), 2.0), 1);
  EXPECT_EQ(countAt(joined, V3(3.3, 0.1, 0), 0.5), 1);
}

TEST(ClassifyComponents, DiscWithBoundaryInsideBallIsEmpty) {
  std::vector<double> radii;
  for (int i = 1; i <= 6; ++i) radii.push_back(0.1 * i);
  Tris disc = polarSurface(radii, 16, [](double) { return 0.0; });
  EXPECT_EQ(countAt(disc, V3(0.05, 0.02, 0), 1.0), 0);  // whole disc (radius 0.6) within r = 1 of x
  EXPECT_EQ(countAt(disc, V3(0.0, 0.0, 0), 0.3), 1);    // small ball: one circle
}

TEST(ClassifyComponents, NonManifoldVertexConnectsBothFans) {
  // Two squares touching at one corner (bowtie): the vertex is non-manifold; inside B it connects
  // them, so the circle arcs on both squares belong to I: 2 components.
  Tris s;
  s.add(V3(0, 0, 0));
  s.add(V3(4, 0, 0));
  s.add(V3(4, 4, 0));
  s.add(V3(0, 4, 0));
  s.add(V3(-4, 0, 0));
  s.add(V3(-4, -4, 0));
  s.add(V3(0, -4, 0));
  s.tri(0, 1, 2);
  s.tri(0, 2, 3);
  s.tri(0, 4, 5);
  s.tri(0, 5, 6);
  Mesh m = toMesh(s);
  ASSERT_EQ(m.faceCount(), 4u);
  MacroTopology t = buildMacroTopology(m);
  EXPECT_EQ(t.nonManifoldVertices, 1u);
  EXPECT_EQ(countAt(s, V3(0.3, 0.5, 0), 2.0), 2);
  // Ball not containing the shared vertex: only the first square's arc.
  EXPECT_EQ(countAt(s, V3(2.5, 2.0, 0), 1.0), 1);
}

// ---- Minimal bounding sphere vs a brute-force oracle ---------------------------------------------

TEST(ClassifyBoundingSphere, MatchesBruteForceMinimum) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 40; ++trial) {
    int n = 3 + trial % 9;
    std::vector<V3> p;
    for (int i = 0; i < n; ++i) p.push_back(V3(U(rng), U(rng), trial % 4 == 0 ? 0.0 : U(rng)));  // some coplanar sets
    Sphere s = minimalBoundingSphere(p);
    for (auto& q : p) EXPECT_LE((q - s.center).norm(), s.radius * (1 + 1e-9));
    // Brute force: the minimal ball is determined by ≤ 4 points; try every subset's circumball.
    double best = 1e300;
    auto tryBall = [&](V3 c) {
      double rr = 0;
      for (auto& q : p) rr = std::max(rr, (q - c).norm());
      best = std::min(best, rr);
    };
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b) {
        tryBall((p[a] + p[b]) * 0.5);
        for (int c = b + 1; c < n; ++c) {
          V3 u = p[b] - p[a], v = p[c] - p[a], w = OpenMesh::cross(u, v);
          if (w.sqrnorm() > 1e-20) tryBall(p[a] + (OpenMesh::cross(w, u) * v.sqrnorm() + OpenMesh::cross(v, w) * u.sqrnorm()) / (2 * w.sqrnorm()));
          for (int d = c + 1; d < n; ++d) {
            V3 z = p[d] - p[a];
            double det = OpenMesh::dot(u, OpenMesh::cross(v, z));
            if (std::abs(det) > 1e-12)
              tryBall(p[a] + (OpenMesh::cross(v, z) * u.sqrnorm() + OpenMesh::cross(z, u) * v.sqrnorm() +
                              OpenMesh::cross(u, v) * z.sqrnorm()) / (2 * det));
          }
        }
      }
    EXPECT_NEAR(s.radius, best, 1e-9 * best) << "trial " << trial;
  }
  // Points on a sphere of known radius, plus interior points.
  std::vector<V3> p;
  for (int i = 0; i < 2000; ++i) {
    V3 d(U(rng), U(rng), U(rng));
    if (d.norm() < 1e-3) continue;
    p.push_back(V3(1, 2, 3) + d.normalized() * (i % 3 ? 2.5 * std::abs(U(rng)) : 2.5));
  }
  Sphere s = minimalBoundingSphere(p);
  EXPECT_NEAR(s.radius, 2.5, 2e-3);
  EXPECT_LT((s.center - V3(1, 2, 3)).norm(), 5e-3);
  EXPECT_LT(minimalBoundingSphere({}).radius, 0);
  EXPECT_EQ(minimalBoundingSphere({V3(1, 1, 1)}).radius, 0);
}

// ---- Full classification (steps 1 + 2) ---------------------------------------------------------

TEST(ClassifyMacro, LargeSphereAllMacroSmallSphereNone) {
  const double r = 1.0;
  auto big = run(icosphere(10.0, 4), r);
  EXPECT_EQ(big.macroFaces, big.macro.size());
  for (int c : big.components) EXPECT_EQ(c, 1);
  // r/2 < R < r: I has one component everywhere (step 1 says potential) but the whole sphere's
  // bounding sphere is smaller than S: step 2 removes it.
  auto mid = run(icosphere(0.75, 3), r);
  EXPECT_EQ(mid.potentialFaces, mid.macro.size());
  EXPECT_EQ(mid.macroFaces, 0u);
  EXPECT_EQ(mid.pieceKept.size(), 1u);
  EXPECT_NEAR(mid.pieceRadius[0], 0.75, 1e-6);
  auto small = run(icosphere(0.4, 3), r);
  EXPECT_EQ(small.macroFaces, 0u);
  EXPECT_EQ(small.potentialFaces, 0u);
}

TEST(ClassifyMacro, ThinCylinderNone) {
  auto res = run(cylinder(0.1, 10.0, 8, 100), 1.0);
  EXPECT_EQ(res.macroFaces, 0u);
  size_t two = 0;
  for (int c : res.components) two += c == 2;
  EXPECT_GT(two, res.components.size() * 3 / 4);
  // A fat cylinder (radius 3 r) is a macro-surface.
  auto fat = run(cylinder(3.0, 12.0, 64, 48), 1.0);
  EXPECT_EQ(fat.macroFaces, fat.macro.size());
}

TEST(ClassifyMacro, RibbonNarrowerThanResolutionNone) {
  const double r = 1.0;
  auto res = run(gridSurface(0, 20, -0.3, 0.3, 100, 3), r);
  EXPECT_EQ(res.macroFaces, 0u);
  size_t two = 0;
  for (int c : res.components) two += c == 2;
  EXPECT_GT(two, res.components.size() * 3 / 4);
  // Wider than 2r: the component count of every face matches the rectangle oracle (1 except near
  // the corners where the circle cuts both sides but misses the corner: two arcs).
  Tris ws = gridSurface(0, 20, -3, 3, 80, 24);
  auto wide = run(ws, r);
  int compared = 0, twos = 0;
  for (int f = 0; f < int(ws.t.size()); ++f) {
    int o = rectangleOracle(0, 20, -3, 3, centroid(ws, f), r);
    if (o < 0) continue;
    ++compared;
    twos += o == 2;
    EXPECT_EQ(wide.components[f], o) << "face " << f << " at " << centroid(ws, f);
    if (o == 1) EXPECT_EQ(wide.macro[f], 1);
  }
  EXPECT_GT(compared, int(ws.t.size()) * 9 / 10);
  EXPECT_GT(twos, 0);  // the corner configuration occurs
}

TEST(ClassifyMacro, SmallDisconnectedPiecesNone) {
  Tris leaves;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0, 10);
  for (int i = 0; i < 60; ++i) {
    V3 c(U(rng), U(rng), U(rng));
    Tris q = gridSurface(c[0], c[0] + 0.4, c[1], c[1] + 0.2, 2, 1, [&](double, double) { return c[2]; });
    leaves.append(q);
    leaves.append(icosphere(0.15, 1, c + V3(0, 0, 0.5)));
  }
  auto res = run(leaves, 1.0);
  EXPECT_EQ(res.macroFaces, 0u);
  for (int c : res.components) EXPECT_EQ(c, 0);
}

TEST(ClassifyMacro, NarrowBumpTopRemovedByStep2) {
  // Fig. 4b: a plane with a narrow tall spike (sides steep, width < r). Along the spike I has two
  // components (cut above and below); near the tip only one, so step 1 marks the tip as potential,
  // but the tip piece is smaller than S: step 2 removes it. The plane far from the spike stays macro.
  const double r = 1.0, sigma = 0.12, H = 4.0;
  std::vector<double> radii;
  for (double q = 0.02; q < 8.0; q *= (q < 0.6 ? 1.12 : 1.08)) radii.push_back(q);
  auto h = [&](double rho) { return H * std::exp(-rho * rho / (2 * sigma * sigma)); };
  Tris s = polarSurface(radii, 24, h);
  auto res = run(s, r);
  size_t tipPotential = 0, tipMacro = 0, farMacro = 0, far = 0;
  for (int f = 0; f < int(s.t.size()); ++f) {
    V3 g = centroid(s, f);
    double rho = std::hypot(g[0], g[1]);
    if (g[2] > H - 0.5) {
      tipPotential += res.potential[f];
      tipMacro += res.macro[f];
    }
    if (rho > 2.5 && rho < 6.5) {
      ++far;
      farMacro += res.macro[f];
    }
  }
  EXPECT_GT(tipPotential, 10u) << "step 1 should see the tip as a potential macro-surface";
  EXPECT_EQ(tipMacro, 0u) << "step 2 must remove the tip";
  EXPECT_EQ(farMacro, far);
  // The spike's flank (mid height) is sub-resolution with two components.
  for (int f = 0; f < int(s.t.size()); ++f) {
    V3 g = centroid(s, f);
    if (g[2] > 1.5 && g[2] < 2.5) {
      EXPECT_EQ(res.components[f], 2);
      EXPECT_EQ(res.macro[f], 0);
    }
  }
}

TEST(ClassifyMacro, PlaneWithSmallHolesStaysMacro) {
  const double r = 1.0;
  // Square holes of side 0.4 r aligned with the 0.2 r grid (so each hole is exactly a square).
  std::vector<V3> holes = {V3(3, 3, 0), V3(7, 3.6, 0), V3(4, 7, 0), V3(7.6, 7.2, 0)};
  auto keep = [&](double x, double y) {
    for (auto& c : holes)
      if (std::abs(x - c[0]) < 0.2 && std::abs(y - c[1]) < 0.2) return false;
    return true;
  };
  Tris s = gridSurface(0, 11, 0, 11, 55, 55, nullptr, keep);
  ASSERT_EQ(s.t.size(), size_t(2 * 55 * 55 - 4 * 8));
  auto res = run(s, r);
  // Faces farther than r from the outer boundary: the small holes never break the macro-surface.
  // Faces within r of the outer boundary (no hole within r of them): the rectangle oracle.
  size_t interior = 0;
  for (int f = 0; f < int(s.t.size()); ++f) {
    V3 g = centroid(s, f);
    double db = std::min({g[0], 11 - g[0], g[1], 11 - g[1]});
    if (db > r) {
      ++interior;
      EXPECT_EQ(res.components[f], 1) << "at " << g;
      EXPECT_EQ(res.macro[f], 1) << "at " << g;
    } else {
      int o = rectangleOracle(0, 11, 0, 11, g, r);
      if (o >= 0) EXPECT_EQ(res.components[f], o) << "at " << g;
    }
  }
  EXPECT_GT(interior, s.t.size() / 2);
  // Large holes (radius 1.2 r, closer than 2r to each other) leave sub-resolution bridges.
  std::vector<V3> big;
  for (double x = 1.5; x < 11; x += 2.9)
    for (double y = 1.5; y < 11; y += 2.9) big.push_back(V3(x, y, 0));
  auto keepBig = [&](double x, double y) {
    for (auto& c : big)
      if (std::hypot(x - c[0], y - c[1]) < 1.2) return false;
    return true;
  };
  auto res2 = run(gridSurface(0, 11, 0, 11, 55, 55, nullptr, keepBig), r);
  EXPECT_LT(res2.macroFaces, res2.macro.size() / 2);
}

namespace {
// Fraction of faces of `b` whose classification differs from the nearest-barycenter face of `a`.
double disagreement(const Tris& a, const ClassifyResult& ra, const Tris& b, const ClassifyResult& rb,
                    std::vector<int>* which = nullptr) {
  size_t diff = 0;
  for (int f = 0; f < int(b.t.size()); ++f) {
    V3 g = centroid(b, f);
    int best = 0;
    double bd = 1e300;
    for (int e = 0; e < int(a.t.size()); ++e) {
      double d = (centroid(a, e) - g).sqrnorm();
      if (d < bd) {
        bd = d;
        best = e;
      }
    }
    if (ra.macro[best] != rb.macro[f]) {
      ++diff;
      if (which) which->push_back(f);
    }
  }
  return double(diff) / double(b.t.size());
}
}  // namespace

TEST(ClassifyMacro, StableAcrossTessellations) {
  const double r = 1.0, sigma = 0.12, H = 4.0;
  auto h = [&](double rho) { return H * std::exp(-rho * rho / (2 * sigma * sigma)); };
  // Two independent polar tessellations (ring spacing grows geometrically near the tip, then more
  // slowly on the plate); the second has ~1.3x finer rings and more segments.
  auto spike = [&](double innerGrow, double outerGrow, int seg) {
    std::vector<double> radii;
    for (double q = 0.02; q < 8.0; q *= (q < 0.6 ? innerGrow : outerGrow)) radii.push_back(q);
    return polarSurface(radii, seg, h);
  };
  Tris a = spike(1.08, 1.04, 32), b = spike(1.06, 1.03, 40);
  auto ra = run(a, r), rb = run(b, r);
  std::vector<int> diff;
  double frac = disagreement(a, ra, b, rb, &diff);
  std::printf("spike: %zu vs %zu faces, %zu disagree (%.3f%%)\n", a.t.size(), b.t.size(), diff.size(), 100 * frac);
  EXPECT_LT(frac, 0.01);  // the bound: within 1% of the faces
  // Every disagreement is near a threshold: on the plane, where B starts to contain a whole
  // horizontal ring of the spike (its far side at distance ≈ r: min_q |(ρ + q, h(q))| = r), which is
  // where S starts to cut the spike in a second, separate circle.
  for (int f : diff) {
    V3 g = centroid(b, f);
    double rho = std::hypot(g[0], g[1]), dmin = 1e300;
    for (double q = 0; q < 1.0; q += 1e-4) dmin = std::min(dmin, std::hypot(rho + q, h(q) - g[2]));
    EXPECT_LT(g[2], 0.01);
    EXPECT_LT(std::abs(dmin - r), 0.1 * r) << "disagreement away from a threshold at rho " << rho << " z " << g[2];
  }
  // Plane with holes at two grid densities.
  std::vector<V3> holes = {V3(3, 3, 0), V3(7, 3.5, 0), V3(4, 7, 0)};
  auto keep = [&](double x, double y) {
    for (auto& c : holes)
      if (std::hypot(x - c[0], y - c[1]) < 0.3) return false;
    return true;
  };
  Tris pa = gridSurface(0, 11, 0, 11, 44, 44, nullptr, keep), pb = gridSurface(0, 11, 0, 11, 60, 60, nullptr, keep);
  std::vector<int> pdiff;
  double pfrac = disagreement(pa, run(pa, r), pb, run(pb, r), &pdiff);
  std::printf("plane with holes: %zu vs %zu faces, %.3f%% disagree\n", pa.t.size(), pb.t.size(), 100 * pfrac);
  EXPECT_LT(pfrac, 0.01);
  // Each disagreement is near a threshold: where S (radius r) starts to reach a hole's rim or the
  // plate's border (distance ≈ r, within the grid's jagged rim of one cell ≈ 0.25).
  for (int f : pdiff) {
    V3 g = centroid(pb, f);
    double best = 1e300;
    for (double d : {g[0], 11 - g[0], g[1], 11 - g[1]}) best = std::min(best, std::abs(d - r));
    for (auto& c : holes) best = std::min(best, std::abs(std::hypot(g[0] - c[0], g[1] - c[1]) - 0.3 - r));
    EXPECT_LT(best, 0.2 * r) << "disagreement away from a threshold at " << g;
  }
  // Spheres at two tessellations.
  auto s3 = run(icosphere(5.0, 3), r), s4 = run(icosphere(5.0, 4), r);
  EXPECT_EQ(s3.macroFaces, s3.macro.size());
  EXPECT_EQ(s4.macroFaces, s4.macro.size());
}

TEST(ClassifyMacro, InvariantUnderVertexAndFaceReordering) {
  const double r = 1.0, sigma = 0.12, H = 4.0;
  std::vector<double> radii;
  for (double q = 0.02; q < 6.0; q *= 1.12) radii.push_back(q);
  Tris spike = polarSurface(radii, 20, [&](double rho) { return H * std::exp(-rho * rho / (2 * sigma * sigma)); });
  Tris mix = spike;
  mix.append(cylinder(0.1, 5.0, 6, 40));
  mix.append(icosphere(0.7, 2, V3(10, 0, 0)));
  mix.append(gridSurface(-0.4, 0.4, 12, 20, 3, 40));  // ribbon
  // Integer-grid plane: exact on-sphere vertices (r = 1 and spacing 0.5 with barycenters on thirds).
  mix.append(gridSurface(20, 30, 0, 10, 20, 20));
  auto ref = run(mix, r);
  for (uint32_t seed : {1u, 2u, 3u}) {
    Permuted p = permute(mix, seed);
    auto res = run(p.tris, r);
    ASSERT_EQ(res.macro.size(), ref.macro.size());
    std::map<int, int> pieceMap;  // permuted piece id -> reference piece id (must be a bijection)
    for (size_t f = 0; f < res.macro.size(); ++f) {
      const int o = p.faceOf[f];
      ASSERT_EQ(res.components[f], ref.components[o]) << "face " << o;
      ASSERT_EQ(res.macro[f], ref.macro[o]) << "face " << o;
      ASSERT_EQ(res.piece[f] < 0, ref.piece[o] < 0);
      if (res.piece[f] >= 0) {
        auto [it, fresh] = pieceMap.emplace(res.piece[f], ref.piece[o]);
        ASSERT_EQ(it->second, ref.piece[o]);
      }
    }
    std::set<int> images;
    for (auto& [k, v] : pieceMap) images.insert(v);
    EXPECT_EQ(images.size(), pieceMap.size());
    EXPECT_EQ(res.macroFaces, ref.macroFaces);
    EXPECT_EQ(res.visitedFaces, ref.visitedFaces);
  }
}

TEST(ClassifyMacro, DeterministicAcrossThreadCounts) {
  Tris mix = icosphere(3.0, 3);
  mix.append(cylinder(0.1, 5.0, 6, 40));
  Mesh m = toMesh(mix);
  auto a = classifyMacroSurfaces(m, 1.0, gIntr);
  tbb::task_arena one(1);
  ClassifyResult b;
  one.execute([&] { b = classifyMacroSurfaces(m, 1.0, gIntr); });
  EXPECT_EQ(a.macro, b.macro);
  EXPECT_EQ(a.components, b.components);
  EXPECT_EQ(a.piece, b.piece);
  EXPECT_EQ(a.pieceRadius, b.pieceRadius);
}

TEST(ClassifyMacro, BadInput) {
  Mesh empty;
  auto e = classifyMacroSurfaces(empty, 1.0, gIntr);
  EXPECT_TRUE(e.macro.empty());
  EXPECT_EQ(e.macroFaces, 0u);
  Mesh m = toMesh(icosphere(1.0, 1));
  EXPECT_THROW(classifyMacroSurfaces(m, 0.0, gIntr), ParamError);
  EXPECT_THROW(classifyMacroSurfaces(m, -1.0, gIntr), ParamError);
  EXPECT_THROW(classifyMacroSurfaces(m, std::nan(""), gIntr), ParamError);
  EXPECT_THROW(classifyMacroSurfaces(m, std::numeric_limits<double>::infinity(), gIntr), ParamError);
  Mesh bad = toMesh(icosphere(1.0, 1));
  bad.editOm().point(TriMesh::VertexHandle(3))[1] = std::nan("");
  EXPECT_THROW(classifyMacroSurfaces(bad, 1.0, gIntr), InputError);
  // Deleted faces are ignored.
  Mesh del = toMesh(icosphere(10.0, 3));
  del.editOm().request_face_status();
  del.editOm().delete_face(TriMesh::FaceHandle(0), false);
  auto d = classifyMacroSurfaces(del, 1.0, gIntr);
  EXPECT_EQ(d.components[0], -1);
  EXPECT_EQ(d.macro[0], 0);
  EXPECT_GT(d.macroFaces, d.macro.size() * 9 / 10);
  // Cancellation.
  std::atomic<bool> cancel{true};
  Interrupter stop(&cancel, nullptr);
  EXPECT_THROW(classifyMacroSurfaces(m, 1.0, stop), Cancelled);
}
