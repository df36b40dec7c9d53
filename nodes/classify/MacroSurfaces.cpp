// Macro-surface analysis: Loubet & Neyret 2017, Sec. 3.1 (steps 1 and 2) and Appendix A
// (computation of the topology of I by mesh exploration). See MacroSurfaces.hpp for the method.
#include "classify/MacroSurfaces.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "lodgraph/error.hpp"

namespace lodgraph::classify {

namespace {

inline bool lexLess(const Vec3& a, const Vec3& b) {
  if (a[0] != b[0]) return a[0] < b[0];
  if (a[1] != b[1]) return a[1] < b[1];
  return a[2] < b[2];
}

inline double dist2(const Vec3& a, const Vec3& b) {
  double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

inline int32_t findRoot(std::vector<int32_t>& p, int32_t a) {
  while (p[a] != a) {
    p[a] = p[p[a]];
    a = p[a];
  }
  return a;
}

}  // namespace

MacroTopology buildMacroTopology(const Mesh& m) {
  const TriMesh& om = m.om();
  MacroTopology t;
  const size_t nv = om.n_vertices(), nf = om.n_faces(), ne = om.n_edges();
  if (const int64_t bad = firstNonFiniteVertex(om); bad >= 0)
    throw InputError("vertex " + std::to_string(bad) + " has a non-finite coordinate", m.sourceName);
  t.pos.resize(nv);
  for (size_t i = 0; i < nv; ++i) t.pos[i] = om.point(TriMesh::VertexHandle(int(i)));
  const bool fstat = om.has_face_status(), estat = om.has_edge_status(), vstat = om.has_vertex_status();
  t.ev.assign(ne, {-1, -1});
  for (size_t i = 0; i < ne; ++i) {
    TriMesh::EdgeHandle e{int(i)};
    if (estat && om.status(e).deleted()) continue;
    auto h = om.halfedge_handle(e, 0);
    int32_t a = om.from_vertex_handle(h).idx(), b = om.to_vertex_handle(h).idx();
    bool swap = lexLess(t.pos[b], t.pos[a]) || (!lexLess(t.pos[a], t.pos[b]) && b < a);
    t.ev[i] = swap ? std::array<int32_t, 2>{b, a} : std::array<int32_t, 2>{a, b};
  }
  t.fv.assign(nf, {-1, -1, -1});
  t.fe.assign(nf, {-1, -1, -1});
  t.ff.assign(nf, {-1, -1, -1});
  t.feSameDir.assign(nf, 0);
  t.faceValid.assign(nf, 0);
  for (size_t i = 0; i < nf; ++i) {
    TriMesh::FaceHandle f{int(i)};
    if (fstat && om.status(f).deleted()) continue;
    auto h = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k) {
      t.fv[i][k] = om.from_vertex_handle(h).idx();
      t.fe[i][k] = om.edge_handle(h).idx();
      auto o = om.opposite_halfedge_handle(h);
      auto g = om.face_handle(o);
      t.ff[i][k] = (g.is_valid() && !(fstat && om.status(g).deleted())) ? g.idx() : -1;
      if (t.ev[t.fe[i][k]][0] == t.fv[i][k]) t.feSameDir[i] |= uint8_t(1u << k);
      h = om.next_halfedge_handle(h);
    }
    if (h != om.halfedge_handle(f)) throw InputError("face " + std::to_string(i) + " is not a triangle", m.sourceName);
    t.faceValid[i] = 1;
  }
  // Faces around non-manifold vertices (several fans meeting at one vertex): they are connected in
  // M through the vertex, which edge adjacency alone would miss.
  t.nmStart.assign(nv + 1, 0);
  std::vector<std::vector<int32_t>> lists;
  std::vector<int32_t> nmIdx(nv, -1);
  for (size_t i = 0; i < nv; ++i) {
    TriMesh::VertexHandle v{int(i)};
    if (vstat && om.status(v).deleted()) continue;
    if (om.is_isolated(v) || om.is_manifold(v)) continue;
    std::vector<int32_t> fs;
    for (auto h : om.voh_range(v)) {
      auto g = om.face_handle(h);
      if (g.is_valid() && !(fstat && om.status(g).deleted())) fs.push_back(g.idx());
    }
    std::sort(fs.begin(), fs.end());
    fs.erase(std::unique(fs.begin(), fs.end()), fs.end());
    nmIdx[i] = int32_t(lists.size());
    lists.push_back(std::move(fs));
  }
  t.nonManifoldVertices = lists.size();
  for (size_t i = 0; i < nv; ++i) t.nmStart[i + 1] = t.nmStart[i] + (nmIdx[i] >= 0 ? int32_t(lists[nmIdx[i]].size()) : 0);
  t.nmFaces.resize(size_t(t.nmStart[nv]));
  for (size_t i = 0; i < nv; ++i)
    if (nmIdx[i] >= 0) std::copy(lists[nmIdx[i]].begin(), lists[nmIdx[i]].end(), t.nmFaces.begin() + t.nmStart[i]);
  return t;
}

Vec3 faceBarycenter(const MacroTopology& t, int32_t f) {
  Vec3 p[3] = {t.pos[t.fv[f][0]], t.pos[t.fv[f][1]], t.pos[t.fv[f][2]]};
  if (lexLess(p[1], p[0])) std::swap(p[0], p[1]);
  if (lexLess(p[2], p[1])) std::swap(p[1], p[2]);
  if (lexLess(p[1], p[0])) std::swap(p[0], p[1]);
  return Vec3((p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0,
              (p[0][2] + p[1][2] + p[2][2]) / 3.0);
}

void ClassifyScratch::prepare(const MacroTopology& t) {
  if (faceStamp.size() != t.faces()) faceStamp.assign(t.faces(), 0);
  if (vertStamp.size() != t.pos.size()) {
    vertStamp.assign(t.pos.size(), 0);
    vertInside.assign(t.pos.size(), 0);
  }
  if (edgeStamp.size() != t.ev.size()) {
    edgeStamp.assign(t.ev.size(), 0);
    edgeCross.assign(t.ev.size(), 0);
    edgeNode.assign(t.ev.size(), -1);
  }
}

ComponentsResult componentsOfI(const MacroTopology& t, int32_t f0, const Vec3& x, double r, ClassifyScratch& s) {
  s.prepare(t);
  if (++s.query == 0) {  // stamp wrap-around: reset once every 2^32 queries
    std::fill(s.faceStamp.begin(), s.faceStamp.end(), 0);
    std::fill(s.vertStamp.begin(), s.vertStamp.end(), 0);
    std::fill(s.edgeStamp.begin(), s.edgeStamp.end(), 0);
    s.query = 1;
  }
  const uint32_t q = s.query;
  const double r2 = r * r;
  s.parent.clear();
  s.stack.clear();

  auto inside = [&](int32_t v) -> bool {
    if (s.vertStamp[v] != q) {
      s.vertStamp[v] = q;
      s.vertInside[v] = dist2(t.pos[v], x) < r2 ? 1 : 0;
    }
    return s.vertInside[v] != 0;
  };
  // Crossing count of edge e with S (0, 1, 2) under the r − ε perturbation; allocates its nodes.
  auto edgeInfo = [&](int32_t e) -> int {
    if (s.edgeStamp[e] != q) {
      s.edgeStamp[e] = q;
      const int32_t a = t.ev[e][0], b = t.ev[e][1];
      const bool ia = inside(a), ib = inside(b);
      int c = 0;
      if (ia != ib) {
        c = 1;
      } else if (!ia) {
        const Vec3& p = t.pos[a];
        const Vec3 d = t.pos[b] - p;
        const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        const double w = (x[0] - p[0]) * d[0] + (x[1] - p[1]) * d[1] + (x[2] - p[2]) * d[2];
        if (dd > 0 && w > 0 && w < dd) {
          const double u = w / dd;
          const Vec3 c0(p[0] + u * d[0], p[1] + u * d[1], p[2] + u * d[2]);
          if (dist2(c0, x) < r2) c = 2;
        }
      }
      s.edgeCross[e] = uint8_t(c);
      if (c) {
        const int32_t base = int32_t(s.parent.size());
        if (base >= 0x7ffffff0) throw ComputeError("macro-surface analysis: more than 2^31 sphere crossings in one ball");
        s.edgeNode[e] = base;
        for (int k = 0; k < c; ++k) s.parent.push_back(base + k);
      }
    }
    return s.edgeCross[e];
  };

  int32_t unions = 0, visited = 0;
  bool loop = false;
  s.faceStamp[f0] = q;
  s.stack.push_back(f0);
  while (!s.stack.empty()) {
    const int32_t f = s.stack.back();
    s.stack.pop_back();
    ++visited;
    const auto& fv = t.fv[f];
    const auto& fe = t.fe[f];
    const uint8_t same = t.feSameDir[f];
    // Crossing points in order along ∂T (v0 -> v1 -> v2 -> v0), each flagged as leaving the disk.
    int32_t node[6];
    bool leaving[6];
    int k = 0;
    for (int i = 0; i < 3; ++i) {
      const int32_t e = fe[i];
      const int c = edgeInfo(e);
      if (c == 1) {
        node[k] = s.edgeNode[e];
        leaving[k++] = inside(fv[i]);
      } else if (c == 2) {
        const bool fwd = (same >> i) & 1u;
        node[k] = s.edgeNode[e] + (fwd ? 0 : 1);  // entering point
        leaving[k++] = false;
        node[k] = s.edgeNode[e] + (fwd ? 1 : 0);  // leaving point
        leaving[k++] = true;
      }
      // Flood fill: the neighbour across e is connected inside B iff e ∩ B ≠ ∅.
      const int32_t g = t.ff[f][i];
      if (g >= 0 && s.faceStamp[g] != q && (c == 2 || inside(t.ev[e][0]) || inside(t.ev[e][1]))) {
        s.faceStamp[g] = q;
        s.stack.push_back(g);
      }
    }
    // Arcs of the circle inside T: each leaving point joins the next crossing point along ∂T.
    for (int j = 0; j < k; ++j) {
      if (!leaving[j]) continue;
      int32_t a = findRoot(s.parent, node[j]), b = findRoot(s.parent, node[(j + 1) % k]);
      if (a != b) {
        s.parent[std::max(a, b)] = std::min(a, b);
        ++unions;
      }
    }
    if (k == 0 && f == f0 && !inside(fv[0]) && !inside(fv[1]) && !inside(fv[2])) loop = true;  // triangle larger than B
    // Non-manifold vertices inside B connect every fan around them.
    if (t.nonManifoldVertices) {
      for (int i = 0; i < 3; ++i) {
        const int32_t v = fv[i];
        if (t.nmStart[v] == t.nmStart[v + 1] || !inside(v)) continue;
        for (int32_t j = t.nmStart[v]; j < t.nmStart[v + 1]; ++j) {
          const int32_t g = t.nmFaces[j];
          if (s.faceStamp[g] != q) {
            s.faceStamp[g] = q;
            s.stack.push_back(g);
          }
        }
      }
    }
  }
  ComponentsResult res;
  res.components = int32_t(s.parent.size()) - unions + (loop ? 1 : 0);
  res.visitedFaces = visited;
  return res;
}

// ---------------------------------------------------------------------------------------------
// Minimal bounding sphere: Welzl (1991), move-to-front variant (Gärtner 1999), support sets of up
// to 4 points. Points are sorted and shuffled with a fixed seed first, so the result does not depend
// on the input order.
namespace {

struct Ball {
  Vec3 c{0, 0, 0};
  double r2 = -1;  // squared radius, -1: empty
};

inline bool contains(const Ball& b, const Vec3& p) {
  if (b.r2 < 0) return false;
  return dist2(b.c, p) <= b.r2 * (1 + 2e-10) + 1e-300;
}

Ball ball2(const Vec3& a, const Vec3& b) {
  Ball r;
  r.c = (a + b) * 0.5;
  r.r2 = std::max(dist2(r.c, a), dist2(r.c, b));
  return r;
}

// Smallest ball with a, b, c on its boundary (circumcircle in their plane); collinear: nullopt-like.
bool ball3(const Vec3& a, const Vec3& b, const Vec3& c, Ball& out) {
  const Vec3 u = b - a, v = c - a;
  const Vec3 w = OpenMesh::cross(u, v);
  const double ww = w.sqrnorm();
  const double scale = u.sqrnorm() * v.sqrnorm();
  if (!(ww > 1e-24 * scale)) return false;
  const Vec3 off = (OpenMesh::cross(w, u) * v.sqrnorm() + OpenMesh::cross(v, w) * u.sqrnorm()) / (2 * ww);
  out.c = a + off;
  out.r2 = std::max({dist2(out.c, a), dist2(out.c, b), dist2(out.c, c)});
  return true;
}

bool ball4(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, Ball& out) {
  const Vec3 u = b - a, v = c - a, w = d - a;
  const double det = OpenMesh::dot(u, OpenMesh::cross(v, w));
  const double scale = std::sqrt(u.sqrnorm() * v.sqrnorm() * w.sqrnorm());
  if (!(std::abs(det) > 1e-12 * scale)) return false;
  const Vec3 off = (OpenMesh::cross(v, w) * u.sqrnorm() + OpenMesh::cross(w, u) * v.sqrnorm() +
                    OpenMesh::cross(u, v) * w.sqrnorm()) /
                   (2 * det);
  out.c = a + off;
  out.r2 = std::max({dist2(out.c, a), dist2(out.c, b), dist2(out.c, c), dist2(out.c, d)});
  return true;
}

// Smallest ball with all support points on the boundary; degenerate support sets fall back to the
// smallest ball through a subset that contains the others.
Ball supportBall(const Vec3* s, int n) {
  Ball b;
  if (n == 0) return b;
  if (n == 1) {
    b.c = s[0];
    b.r2 = 0;
    return b;
  }
  if (n == 2) return ball2(s[0], s[1]);
  auto best = [&](const Ball& cand, Ball& cur, const Vec3* pts, int m) {
    for (int i = 0; i < m; ++i)
      if (!contains(cand, pts[i])) return;
    if (cur.r2 < 0 || cand.r2 < cur.r2) cur = cand;
  };
  if (n == 3) {
    if (ball3(s[0], s[1], s[2], b)) return b;
    Ball cur;
    best(ball2(s[0], s[1]), cur, s, 3);
    best(ball2(s[0], s[2]), cur, s, 3);
    best(ball2(s[1], s[2]), cur, s, 3);
    return cur;
  }
  if (ball4(s[0], s[1], s[2], s[3], b)) return b;
  Ball cur;
  for (int i = 0; i < 4; ++i) {
    Vec3 t3[3];
    int m = 0;
    for (int j = 0; j < 4; ++j)
      if (j != i) t3[m++] = s[j];
    Ball c3;
    if (ball3(t3[0], t3[1], t3[2], c3)) best(c3, cur, s, 4);
  }
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) best(ball2(s[i], s[j]), cur, s, 4);
  return cur;
}

struct Welzl {
  std::vector<Vec3> pts;
  std::vector<int32_t> next, prev;  // doubly linked list for move-to-front
  int32_t head = -1;
  Vec3 support[4];
  int ns = 0;
  Ball ball;

  void moveToFront(int32_t i) {
    if (i == head) return;
    const int32_t p = prev[i], n = next[i];
    next[p] = n;
    if (n >= 0) prev[n] = p;
    prev[i] = -1;
    next[i] = head;
    prev[head] = i;
    head = i;
  }
  // mtf_mb(end): the smallest ball of the list's points before `end` (exclusive) with the current
  // support points on its boundary.
  void mtf(int32_t end) {
    ball = supportBall(support, ns);
    if (ns == 4) return;
    for (int32_t i = head; i != end;) {
      const int32_t nxt = next[i];
      if (!contains(ball, pts[i])) {
        support[ns++] = pts[i];
        mtf(i);
        --ns;
        moveToFront(i);
      }
      i = nxt;
    }
  }
};

}  // namespace

Sphere minimalBoundingSphere(std::vector<Vec3> points) {
  Sphere out;
  if (points.empty()) return out;
  std::sort(points.begin(), points.end(), lexLess);
  points.erase(std::unique(points.begin(), points.end()), points.end());
  // Deterministic shuffle (splitmix64 counter-based) for Welzl's expected linear time.
  uint64_t state = 0x9E3779B97F4A7C15ull ^ points.size();
  for (size_t i = points.size(); i > 1; --i) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    std::swap(points[i - 1], points[z % i]);
  }
  Welzl w;
  w.pts = std::move(points);
  const int32_t n = int32_t(w.pts.size());
  w.next.resize(n);
  w.prev.resize(n);
  for (int32_t i = 0; i < n; ++i) {
    w.next[i] = i + 1 < n ? i + 1 : -1;
    w.prev[i] = i - 1;
  }
  w.head = 0;
  w.mtf(-1);
  // Welzl's result is exact in exact arithmetic; with rounding, grow it to contain every point.
  double r2 = w.ball.r2;
  for (const auto& p : w.pts) r2 = std::max(r2, dist2(w.ball.c, p));
  out.center = w.ball.c;
  out.radius = std::sqrt(r2);
  return out;
}

// ---------------------------------------------------------------------------------------------
ClassifyResult classifyMacroSurfaces(const Mesh& welded, double r, Interrupter& interrupter) {
  if (!std::isfinite(r) || !(r > 0))
    throw ParamError("resolution", "must be a finite number > 0 (world units), got " + std::to_string(r));
  MacroTopology topo = buildMacroTopology(welded);
  return classifyMacroSurfaces(topo, r, interrupter);
}

ClassifyResult classifyMacroSurfaces(const MacroTopology& t, double r, Interrupter& interrupter) {
  if (!std::isfinite(r) || !(r > 0))
    throw ParamError("resolution", "must be a finite number > 0 (world units), got " + std::to_string(r));
  using Clock = std::chrono::steady_clock;
  const size_t nf = t.faces();
  ClassifyResult res;
  res.nonManifoldVertices = t.nonManifoldVertices;
  res.macro.assign(nf, 0);
  res.potential.assign(nf, 0);
  res.components.assign(nf, -1);
  res.piece.assign(nf, -1);
  if (nf == 0) return res;

  // Step 1: per triangle, in chunks (checkpoint between chunks, from the calling thread).
  auto t0 = Clock::now();
  std::vector<int32_t> visited(nf, 0);
  tbb::enumerable_thread_specific<ClassifyScratch> scratch;
  const size_t chunk = 8192;
  for (size_t begin = 0; begin < nf; begin += chunk) {
    interrupter.checkpoint(float(0.9 * double(begin) / double(nf)));
    const size_t end = std::min(nf, begin + chunk);
    tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, 64), [&](const tbb::blocked_range<size_t>& rg) {
      ClassifyScratch& s = scratch.local();
      for (size_t f = rg.begin(); f != rg.end(); ++f) {
        if (!t.faceValid[f]) continue;
        const Vec3 x = faceBarycenter(t, int32_t(f));
        ComponentsResult c = componentsOfI(t, int32_t(f), x, r, s);
        res.components[f] = c.components;
        res.potential[f] = c.components == 1 ? 1 : 0;
        visited[f] = c.visitedFaces;
      }
    });
  }
  for (size_t f = 0; f < nf; ++f) {
    res.visitedFaces += uint64_t(visited[f]);
    res.potentialFaces += res.potential[f];
  }
  auto t1 = Clock::now();
  interrupter.checkpoint(0.9f);

  // Step 2: pieces of potential-macro faces over edge adjacency, numbered by their lowest face.
  std::vector<int32_t> stack;
  std::vector<std::vector<int32_t>> pieceFaceList;
  for (size_t f0 = 0; f0 < nf; ++f0) {
    if (!res.potential[f0] || res.piece[f0] >= 0) continue;
    const int32_t id = int32_t(pieceFaceList.size());
    pieceFaceList.emplace_back();
    auto& list = pieceFaceList.back();
    res.piece[f0] = id;
    stack.push_back(int32_t(f0));
    while (!stack.empty()) {
      int32_t f = stack.back();
      stack.pop_back();
      list.push_back(f);
      for (int i = 0; i < 3; ++i) {
        int32_t g = t.ff[f][i];
        if (g >= 0 && res.potential[g] && res.piece[g] < 0) {
          res.piece[g] = id;
          stack.push_back(g);
        }
      }
    }
  }
  const size_t np = pieceFaceList.size();
  res.pieceRadius.assign(np, 0);
  res.pieceKept.assign(np, 0);
  res.pieceFaces.assign(np, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, np, 1), [&](const tbb::blocked_range<size_t>& rg) {
    std::vector<Vec3> pts;
    for (size_t p = rg.begin(); p != rg.end(); ++p) {
      const auto& list = pieceFaceList[p];
      res.pieceFaces[p] = int32_t(list.size());
      pts.clear();
      Vec3 lo(1e300, 1e300, 1e300), hi(-1e300, -1e300, -1e300);
      for (int32_t f : list)
        for (int k = 0; k < 3; ++k) {
          const Vec3& q = t.pos[t.fv[f][k]];
          pts.push_back(q);
          lo.minimize(q);
          hi.maximize(q);
        }
      // Cheap bounds on the minimal radius R: maxExtent/2 ≤ R ≤ |diagonal|/2.
      const Vec3 ext = hi - lo;
      const double lower = 0.5 * std::max({ext[0], ext[1], ext[2]}), upper = 0.5 * ext.norm();
      double radius;
      if (upper <= r) radius = upper;       // certainly not larger than S (radius reported: upper bound)
      else if (lower > r) radius = lower;   // certainly larger than S (radius reported: lower bound)
      else radius = minimalBoundingSphere(pts).radius;
      res.pieceRadius[p] = radius;
      res.pieceKept[p] = radius > r ? 1 : 0;
    }
  });
  for (size_t p = 0; p < np; ++p) res.keptPieces += res.pieceKept[p];
  for (size_t f = 0; f < nf; ++f) {
    res.macro[f] = (res.piece[f] >= 0 && res.pieceKept[res.piece[f]]) ? 1 : 0;
    res.macroFaces += res.macro[f];
  }
  auto t2 = Clock::now();
  res.step1Seconds = std::chrono::duration<double>(t1 - t0).count();
  res.step2Seconds = std::chrono::duration<double>(t2 - t1).count();
  interrupter.checkpoint(1.0f);
  return res;
}

}  // namespace lodgraph::classify
