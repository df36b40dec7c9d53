// Tests of the macro-surface simplification + BRDF pre-filtering (Loubet & Neyret 2017, Sec. 4.1, 4.3,
// eq. 4.4-4.12, Appendix B). Properties checked: conservation of the area-weighted mean (eq. 4.10),
// the weight identities of eq. 4.11, untouched faces, legality invariants of the output (edge length,
// no flip, manifold), roughening / anisotropy of pre-filtered SGGX (Fig. 8), replay == recompute.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/node.hpp"
#include "io/ReadMesh.hpp"
#include "simplify/edge_collapse.hpp"
#include "icosphere.hpp"
#include "mesh_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;
namespace S = lodgraph::simplify;
using Vec3 = OpenMesh::Vec3d;

namespace {

Mesh buildMesh(const std::vector<Vec3>& pts, const std::vector<std::array<int, 3>>& tris) {
  Mesh m;
  std::vector<TriMesh::VertexHandle> vh;
  for (auto& p : pts) vh.push_back(m.editOm().add_vertex(p));
  for (auto& t : tris) {
    auto f = m.addTriangle(vh[t[0]], vh[t[1]], vh[t[2]]);
    EXPECT_TRUE(f.is_valid());
    if (f.is_valid()) {
      m.macro[f] = 1;
      m.source[f] = f.idx();
    }
  }
  return m;
}

// n x n grid of quads on [0,1]^2 (z = 0), interior vertices jittered by `jitter` cells.
Mesh makeGrid(int n, double jitter, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec3> pts;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      double x = double(i) / n, y = double(j) / n;
      if (i > 0 && i < n && j > 0 && j < n) x += jitter * u(rng) / n, y += jitter * u(rng) / n;
      pts.emplace_back(x, y, 0.0);
    }
  std::vector<std::array<int, 3>> tris;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      if ((i + j) % 2) {
        tris.push_back({a, b, d}), tris.push_back({a, d, c});
      } else {
        tris.push_back({a, b, c}), tris.push_back({b, d, c});
      }
    }
  return buildMesh(pts, tris);
}

// Icosphere of radius 1 with `levels` midpoint subdivisions, optionally displaced radially by
// r(θ) = 1 + amp·sin(k·θ) (θ polar angle: grooves along the parallels).
Mesh makeSphere(int levels, double amp = 0.0, double k = 0.0) {
  std::vector<Vec3> pts;
  std::vector<std::array<int, 3>> tris;
  lodgraph::test::icosphere(levels, pts, tris);
  if (amp != 0)
    for (auto& p : pts) p *= 1.0 + amp * std::sin(k * std::acos(std::clamp(p[2], -1.0, 1.0)));
  return buildMesh(pts, tris);
}

// The halfedge of input corner `src` (= 3F + k: corner k of face F from its halfedge_handle). Output corner k of
// face f comes from input corner 3 * outFaceSource[f] + k (CollapseRecord::outFaceSource).
TriMesh::HalfedgeHandle inputCorner(const TriMesh& om, uint32_t src) {
  auto h = om.halfedge_handle(TriMesh::FaceHandle(int(src / 3)));
  for (uint32_t j = 0; j < src % 3; ++j) h = om.next_halfedge_handle(h);
  return h;
}

// Root of v in a union-find over a record's ops (parent[from] = to, -1 for a vertex never removed).
size_t rootOf(const std::vector<int64_t>& parent, size_t v) {
  while (parent[v] >= 0) v = size_t(parent[v]);
  return v;
}

Vec3 faceNormal(const TriMesh& om, TriMesh::FaceHandle f) {
  auto h = om.halfedge_handle(f);
  Vec3 a = om.point(om.to_vertex_handle(h)), b = om.point(om.to_vertex_handle(om.next_halfedge_handle(h))),
       c = om.point(om.from_vertex_handle(h));
  return OpenMesh::cross(b - a, c - a);
}
double area(const TriMesh& om, TriMesh::FaceHandle f) { return 0.5 * faceNormal(om, f).norm(); }

void randomAttributes(Mesh& m, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (auto f : m.om().faces()) {
    Rgb a{u(rng), u(rng), u(rng)}, s{u(rng), u(rng), u(rng)};
    m.albedo[f] = a;
    m.specular[f] = s;
    m.coverage[f] = u(rng);
    Vec3 n(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    if (n.norm() < 1e-3) n = Vec3(0, 0, 1);
    Sggx g = surfaceSggx(n.normalized(), 0.05 + u(rng));
    m.sggx[f] = g;
    m.material[f] = int(rng() % 3);
  }
}

// The filtered channels of every face (the documented layout of simplifyMacroSurfaces' inline array: albedo RGB,
// specular RGB, coverage, SGGX in Mitsuba order), read here from the named columns: an oracle independent of the
// library's own gatherAttributes / loadChannels.
std::vector<double> namedChannels(const Mesh& m) {
  static_assert(S::kChannels == 13);
  std::vector<double> a;
  for (auto f : m.om().faces()) {
    for (int c = 0; c < 3; ++c) a.push_back(m.albedo[f][c]);
    for (int c = 0; c < 3; ++c) a.push_back(m.specular[f][c]);
    a.push_back(m.coverage[f]);
    for (int c = 0; c < 6; ++c) a.push_back(m.sggx[f][c]);
  }
  return a;
}

// Output face f of `out` against the 13 channels at d (as namedChannels), exactly (float of the double).
::testing::AssertionResult faceEqualsChannels(const Mesh& out, TriMesh::FaceHandle f, const double* d) {
  for (int c = 0; c < 3; ++c)
    if (out.albedo[f][c] != float(d[c]) || out.specular[f][c] != float(d[3 + c]))
      return ::testing::AssertionFailure() << "face " << f.idx() << " albedo/specular " << c;
  if (out.coverage[f] != float(d[6])) return ::testing::AssertionFailure() << "face " << f.idx() << " coverage";
  for (int c = 0; c < 6; ++c)
    if (out.sggx[f][c] != float(d[7 + c])) return ::testing::AssertionFailure() << "face " << f.idx() << " sggx " << c;
  return ::testing::AssertionSuccess();
}

// Area-weighted mean of every channel (namedChannels) over the faces.
std::array<double, S::kChannels> areaMean(const Mesh& m, double* totalArea = nullptr) {
  std::array<double, S::kChannels> s{};
  double at = 0;
  const auto a = namedChannels(m);
  for (auto f : m.om().faces()) {
    const double w = area(m.om(), f);
    at += w;
    for (int c = 0; c < S::kChannels; ++c) s[c] += w * a[size_t(f.idx()) * S::kChannels + c];
  }
  for (auto& x : s) x /= at;
  if (totalArea) *totalArea = at;
  return s;
}

using lodgraph::test::meshBytes;
std::string recordBytes(const CollapseRecord& r) {
  ByteWriter w;
  serializeCollapseRecord(r, w);
  return w.take();
}

double signedVolume(const TriMesh& om) {
  double v = 0;
  for (auto f : om.faces()) {
    auto h = om.halfedge_handle(f);
    Vec3 a = om.point(om.to_vertex_handle(h)), b = om.point(om.to_vertex_handle(om.next_halfedge_handle(h))),
         c = om.point(om.from_vertex_handle(h));
    v += OpenMesh::dot(c, OpenMesh::cross(a, b)) / 6.0;
  }
  return v;
}

// Eigenvalues (ascending) and eigenvectors (columns) of a symmetric 3x3 matrix (cyclic Jacobi).
void eigSym3(const Sggx& s, double ev[3], Vec3 vec[3]) {
  double a[3][3] = {{s[kSxx], s[kSxy], s[kSxz]}, {s[kSxy], s[kSyy], s[kSyz]}, {s[kSxz], s[kSyz], s[kSzz]}};
  double v[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = std::abs(a[0][1]) + std::abs(a[0][2]) + std::abs(a[1][2]);
    if (off < 1e-15) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (std::abs(a[p][q]) < 1e-300) continue;
        double th = 0.5 * std::atan2(2 * a[p][q], a[q][q] - a[p][p]);
        double c = std::cos(th), sn = std::sin(th);
        for (int k = 0; k < 3; ++k) {
          double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - sn * akq, a[k][q] = sn * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {
          double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - sn * aqk, a[q][k] = sn * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {
          double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - sn * vkq, v[k][q] = sn * vkp + c * vkq;
        }
      }
  }
  int idx[3] = {0, 1, 2};
  std::sort(idx, idx + 3, [&](int x, int y) { return a[x][x] < a[y][y]; });
  for (int i = 0; i < 3; ++i) ev[i] = a[idx[i]][idx[i]], vec[i] = Vec3(v[0][idx[i]], v[1][idx[i]], v[2][idx[i]]);
}

struct Simplified {
  std::shared_ptr<CollapseRecord> rec;
  std::shared_ptr<Mesh> mesh;
  S::Stats st;
};
Simplified run(const Mesh& m, double r, S::Placement pl = S::Options{}.placement) {
  Interrupter intr;
  Simplified s;
  S::Options o;
  o.resolution = r;
  o.placement = pl;
  s.rec = S::simplifyMacroSurfaces(m, o, intr, &s.st);
  s.mesh = S::replayPrefilter(*s.rec, m, intr);
  return s;
}

double maxEdge(const TriMesh& om) {
  double l = 0;
  for (auto e : om.edges()) l = std::max(l, om.calc_edge_length(e));
  return l;
}

}  // namespace

// (1) Planar mesh, random attributes: the area-weighted mean of every channel is preserved (eq. 4.10). Also with
// a sub-resolution band over the first rows of faces: the collapse loop then works on a strict subset of the faces
// with its own local face ids, which the record must translate back to input ids (the band's faces are unchanged
// and the macro region's border is locked, so the mean over all faces is still preserved exactly).
TEST(Simplify, PlanarMeanPreserved) {
 for (int band = 0; band < 2; ++band) {
  SCOPED_TRACE(band ? "sub-resolution band" : "all macro");
  Mesh m = makeGrid(40, 0.3, 7);
  randomAttributes(m, 11);
  if (band)
    for (auto f : m.om().faces())
      if (m.om().calc_face_centroid(f)[1] < 0.35) m.macro[f] = 0;
  double a0 = 0, a1 = 0;
  auto before = areaMean(m, &a0);
  const double r = 4.0 / 40;
  auto s = run(m, r);
  ASSERT_GT(s.st.collapses, m.faceCount() / (band ? 6 : 4)) << "too few collapses for a meaningful test";
  ASSERT_EQ(s.st.macroFaces < s.st.inputFaces, band == 1);
  auto after = areaMean(*s.mesh, &a1);
  EXPECT_NEAR(a1, a0, 1e-12 * a0);  // locked boundary, planar: area is exact
  for (int c = 0; c < S::kChannels; ++c) {
    const double tol = 1e-5 * std::max(std::abs(before[c]), 1e-3);
    EXPECT_NEAR(after[c], before[c], tol) << "channel " << c;
  }
  // Pre-filtering must actually have mixed attributes (otherwise the check above proves nothing).
  size_t changed = 0;
  for (auto f : s.mesh->om().faces()) {
    auto F = TriMesh::FaceHandle(int(s.rec->outFaceSource[f.idx()]));
    if (s.mesh->albedo[f] != m.albedo[F]) ++changed;
  }
  EXPECT_GT(changed, s.mesh->faceCount() / (band ? 5 : 2));
 }
}

// (2a) Eq. 4.11 weight identities on random area sets (with collapsed faces, A' = 0).
TEST(Simplify, WeightIdentitiesRandomAreas) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  size_t ties = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const size_t n = 3 + rng() % 12;
    std::vector<double> A(n), Ap(n);
    for (size_t i = 0; i < n; ++i) A[i] = 0.01 + u(rng), Ap[i] = 0.01 + u(rng) * (trial % 3 ? 1.0 : 3.0);
    Ap[0] = Ap[1] = 0;  // the two collapsed faces
    const bool tie = trial % 5 == 0 && n >= 4;
    if (tie) {  // an exact tie w_2 = w'_2 (integer areas: A_2 / sum A and A'_2 / sum A' are the same rational)
      double sa = 0, so = 0, k = 0;
      for (size_t i = 0; i < n; ++i) sa += (A[i] = double(1 + rng() % 100));
      for (size_t i = 3; i < n; ++i) {
        const double ki = double(1 + rng() % 100);
        k += ki, so += (Ap[i] = ki * (sa - A[2]));
      }
      Ap[2] = A[2] * k;  // A'_2 / (so + A'_2) = A_2 k / (k (sa - A_2) + A_2 k) = A_2 / sa
      ASSERT_EQ(A[2] / sa, Ap[2] / (so + Ap[2]));
    }
    S::CompactWeights cw;
    ASSERT_TRUE(S::prefilterWeights(A.data(), Ap.data(), n, cw));
    if (tie) {  // the tied face neither gives nor takes: it keeps its own BRDF
      EXPECT_EQ(std::count(cw.lIdx.begin(), cw.lIdx.end(), 2u) + std::count(cw.gIdx.begin(), cw.gIdx.end(), 2u), 0)
          << "trial " << trial;
      ++ties;
    }
    auto W = S::expandWeights(cw, Ap.data(), n);
    double sa = 0, sap = 0;
    for (size_t i = 0; i < n; ++i) sa += A[i], sap += Ap[i];
    for (size_t i = 0; i < n; ++i) {
      double lhs = 0;
      for (size_t j = 0; j < n; ++j) lhs += Ap[j] / sap * W[j * n + i];
      EXPECT_NEAR(lhs, A[i] / sa, 1e-12) << "trial " << trial << " face " << i;
    }
    for (size_t j = 0; j < n; ++j) {
      double rs = 0;
      for (size_t i = 0; i < n; ++i) {
        EXPECT_GE(W[j * n + i], 0.0);
        EXPECT_LE(W[j * n + i], 1.0);
        rs += W[j * n + i];
      }
      if (Ap[j] > 0) EXPECT_NEAR(rs, 1.0, 1e-12);
      // Each new triangle keeps as much of its own BRDF as possible: w^j_j = min(1, w_j / w'_j).
      if (Ap[j] > 0) EXPECT_NEAR(W[j * n + j], std::min(1.0, (A[j] / sa) / (Ap[j] / sap)), 1e-12);
    }
  }
  EXPECT_GT(ties, 300u);
}

// (2b) Property test over random collapses on a curved mesh: areas from actual collapses; the
// compact weights applied by applyOp equal the full matrix product of eq. 4.11.
TEST(Simplify, WeightIdentitiesRandomCollapses) {
  Mesh m = makeSphere(3);
  randomAttributes(m, 5);
  TriMesh& om = m.editOm();
  std::mt19937 rng(9);
  std::vector<double> attrs = S::gatherAttributes(m);
  int done = 0;
  for (int trial = 0; trial < 4000 && done < 300; ++trial) {
    auto e = om.edge_handle(int(rng() % om.n_edges()));
    if (om.status(e).deleted()) continue;
    auto h = om.halfedge_handle(e, rng() % 2);
    if (!om.is_collapse_ok(h)) continue;
    auto from = om.from_vertex_handle(h), to = om.to_vertex_handle(h);
    const double t = std::uniform_real_distribution<double>(0, 1)(rng);
    Vec3 p = (1 - t) * om.point(from) + t * om.point(to);
    std::vector<TriMesh::FaceHandle> faces;
    std::set<int> seen;
    for (auto v : {from, to})
      for (auto f : om.vf_range(v))
        if (seen.insert(f.idx()).second) faces.push_back(f);
    std::vector<double> A, Ap;
    for (auto f : faces) A.push_back(area(om, f));
    Vec3 pf = om.point(from), pt = om.point(to);
    om.set_point(from, p), om.set_point(to, p);
    auto fl = om.face_handle(h), fr = om.face_handle(om.opposite_halfedge_handle(h));
    for (auto f : faces) Ap.push_back((f == fl || f == fr) ? 0.0 : area(om, f));
    om.set_point(from, pf), om.set_point(to, pt);
    S::CompactWeights cw;
    if (!S::prefilterWeights(A.data(), Ap.data(), faces.size(), cw)) continue;
    const size_t n = faces.size();
    auto W = S::expandWeights(cw, Ap.data(), n);
    double sa = 0, sap = 0;
    for (size_t i = 0; i < n; ++i) sa += A[i], sap += Ap[i];
    for (size_t i = 0; i < n; ++i) {
      double lhs = 0;
      for (size_t j = 0; j < n; ++j) lhs += Ap[j] / sap * W[j * n + i];
      ASSERT_NEAR(lhs, A[i] / sa, 1e-12);
      for (size_t j = 0; j < n; ++j) ASSERT_TRUE(W[j * n + i] >= 0 && W[j * n + i] <= 1);
    }
    for (size_t j = 0; j < n; ++j) {
      double rs = 0;
      for (size_t i = 0; i < n; ++i) rs += W[j * n + i];
      if (Ap[j] > 0) ASSERT_NEAR(rs, 1.0, 1e-12);
    }
    // applyOp (float-stored weights, as in the record) == W * f within float rounding of the weights.
    CollapseRecord rec;
    CollapseOp op;
    op.first = 0, op.nL = uint32_t(cw.lIdx.size()), op.nG = uint32_t(cw.gIdx.size());
    for (size_t k = 0; k < cw.lIdx.size(); ++k) rec.entryFace.push_back(faces[cw.lIdx[k]].idx()), rec.entryWeight.push_back(float(cw.c[k]));
    for (size_t k = 0; k < cw.gIdx.size(); ++k) rec.entryFace.push_back(faces[cw.gIdx[k]].idx()), rec.entryWeight.push_back(float(cw.a[k]));
    std::vector<double> expect(n * S::kChannels, 0.0);
    for (size_t j = 0; j < n; ++j)
      for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < S::kChannels; ++c)
          expect[j * S::kChannels + c] += W[j * n + i] * attrs[size_t(faces[i].idx()) * S::kChannels + c];
    S::applyOp(rec, op, attrs.data());
    for (size_t j = 0; j < n; ++j) {
      if (Ap[j] == 0) continue;
      for (int c = 0; c < S::kChannels; ++c)
        ASSERT_NEAR(attrs[size_t(faces[j].idx()) * S::kChannels + c], expect[j * S::kChannels + c], 1e-6);
    }
    om.collapse(h);
    om.set_point(to, p);
    ++done;
  }
  EXPECT_GE(done, 200);
}

// (1b) Eq. 4.10 collapse by collapse on a curved mesh with a sub-resolution cap, both placements: the test replays
// the record's geometry on its own (union-find over the ops, each vertex's current faces, positions from op.pos)
// and, for every op, takes the set M the eq. 4.11 weights are defined on (the two collapsed faces, the faces of
// `from`, and those of `to` if `to` moves) with its areas before and after from that geometry. Applying the op
// (applyOp, float weights) must preserve the area-weighted mean over M of every channel to 1e-5 relative, and the
// op may only name faces of M.
TEST(Simplify, EachCollapsePreservesLocalMean) {
  Mesh m = makeSphere(4, 0.02, 20);
  for (auto f : m.om().faces())
    if (m.om().calc_face_centroid(f)[2] > 0.8) m.macro[f] = 0;
  randomAttributes(m, 41);
  const TriMesh& im = m.om();
  const size_t nv = im.n_vertices(), nf = im.n_faces();
  for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
    auto s = run(m, 4 * maxEdge(im), pl);
    const CollapseRecord& rec = *s.rec;
    ASSERT_GT(rec.ops.size(), 300u);
    std::vector<int64_t> parent(nv, -1);
    std::vector<Vec3> P(nv);
    std::vector<std::vector<uint32_t>> faces(nv);  // per root: its faces (dead ones filtered on use)
    std::vector<std::array<uint32_t, 3>> corner(nf);
    std::vector<uint8_t> alive(nf, 1);
    for (size_t v = 0; v < nv; ++v) P[v] = im.point(TriMesh::VertexHandle(int(v)));
    for (auto F : im.faces()) {
      int k = 0;
      for (auto v : im.fv_range(F)) corner[size_t(F.idx())][size_t(k++)] = uint32_t(v.idx()), faces[size_t(v.idx())].push_back(uint32_t(F.idx()));
    }
    auto root = [&](uint32_t v) { return uint32_t(rootOf(parent, v)); };
    auto faceArea = [&](uint32_t F, uint32_t from, uint32_t to, const Vec3* moved) {
      Vec3 c[3];
      uint32_t r[3];
      for (int k = 0; k < 3; ++k) {
        r[k] = root(corner[F][size_t(k)]);
        if (moved && r[k] == from) r[k] = to;
        c[k] = moved && r[k] == to ? *moved : P[r[k]];
      }
      if (r[0] == r[1] || r[1] == r[2] || r[0] == r[2]) return 0.0;
      return 0.5 * OpenMesh::cross(c[1] - c[0], c[2] - c[0]).norm();
    };
    std::vector<double> attrs = namedChannels(m);
    size_t mixed = 0;
    for (size_t t = 0; t < rec.ops.size(); ++t) {
      const CollapseOp& op = rec.ops[t];
      const Vec3 p(op.pos[0], op.pos[1], op.pos[2]);
      const bool moveTo = !(p == P[op.to]);
      std::vector<uint32_t> M;
      std::set<uint32_t> inM;
      for (uint32_t v : {op.from, op.to})
        for (uint32_t F : faces[v]) {
          if (!alive[F] || inM.count(F)) continue;
          bool both = false, hasFrom = false, hasTo = false;
          for (uint32_t c : corner[F]) hasFrom |= root(c) == op.from, hasTo |= root(c) == op.to;
          both = hasFrom && hasTo;
          if (v == op.to && !moveTo && !both) continue;
          M.push_back(F), inM.insert(F);
        }
      for (uint32_t k = 0; k < op.nL + op.nG; ++k) ASSERT_TRUE(inM.count(rec.entryFace[op.first + k])) << "op " << t;
      std::array<double, S::kChannels> before{}, after{};
      double sa = 0, sap = 0;
      std::vector<double> Ap(M.size());
      for (size_t i = 0; i < M.size(); ++i) {
        const double A = faceArea(M[i], op.from, op.to, nullptr);
        Ap[i] = faceArea(M[i], op.from, op.to, &p);
        sa += A, sap += Ap[i];
        for (int c = 0; c < S::kChannels; ++c) before[size_t(c)] += A * attrs[size_t(M[i]) * S::kChannels + size_t(c)];
      }
      S::applyOp(rec, op, attrs.data());
      for (size_t i = 0; i < M.size(); ++i)
        for (int c = 0; c < S::kChannels; ++c) after[size_t(c)] += Ap[i] * attrs[size_t(M[i]) * S::kChannels + size_t(c)];
      for (int c = 0; c < S::kChannels; ++c) {
        const double b = before[size_t(c)] / sa, a = after[size_t(c)] / sap;
        ASSERT_NEAR(a, b, 1e-5 * std::max(std::abs(b), 0.1)) << "op " << t << " channel " << c << " placement " << int(pl);
      }
      mixed += op.nG > 0;
      // The geometry after the op.
      for (uint32_t F : M)
        if (faceArea(F, op.from, op.to, &p) == 0.0) alive[F] = 0;
      parent[op.from] = op.to;
      P[op.to] = p;
      faces[op.to].insert(faces[op.to].end(), faces[op.from].begin(), faces[op.from].end());
    }
    EXPECT_GT(mixed, rec.ops.size() / 2);
    size_t survivors = 0;
    for (size_t F = 0; F < nf; ++F) survivors += alive[F];
    EXPECT_EQ(survivors, s.mesh->faceCount());
  }
}

// (3) Faces not adjacent to any collapse keep their attributes exactly; sub-resolution faces are
// identical to the input (geometry and attributes); record weights are valid.
TEST(Simplify, UntouchedAndSubResolutionFaces) {
  Mesh m = makeGrid(40, 0.3, 21);
  // Stretch the cells right of x = 0.8 four times (edges 0.1 > r): faces there are mostly not adjacent
  // to any collapse.
  for (auto v : m.om().vertices()) {
    auto p = m.om().point(v);
    if (p[0] > 0.8) m.editOm().set_point(v, Vec3(0.8 + 4 * (p[0] - 0.8), p[1], p[2]));
  }
  randomAttributes(m, 23);
  {  // distinct per-corner UVs
    std::mt19937 rng(29);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto h : m.om().halfedges())
      if (m.om().face_handle(h).is_valid()) m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(u(rng), u(rng)));
  }
  // A disc of sub-resolution faces and a band of them.
  for (auto f : m.om().faces()) {
    Vec3 c = m.om().calc_face_centroid(f);
    bool sub = (c - Vec3(0.3, 0.3, 0)).norm() < 0.12 || (c[0] > 0.7 && c[0] < 0.75);
    m.macro[f] = sub ? 0 : 1;
  }
  auto s = run(m, 3.5 / 40);
  ASSERT_GT(s.st.collapses, 300u);
  std::set<uint32_t> touchedV;
  for (auto& op : s.rec->ops) touchedV.insert(op.from), touchedV.insert(op.to);
  size_t untouched = 0, sub = 0;
  for (auto F : m.om().faces()) {
    bool adj = false;
    for (auto v : m.om().fv_range(F)) adj |= touchedV.count(uint32_t(v.idx())) > 0;
    const bool isSub = !m.macro[F];
    if (adj && !isSub) continue;
    const int32_t f = s.rec->faceMap[F.idx()];
    ASSERT_GE(f, 0) << "face " << F.idx() << " vanished without being adjacent to a collapse";
    auto fo = TriMesh::FaceHandle(f);
    const TriMesh& oo = s.mesh->om();
    EXPECT_EQ(s.mesh->albedo[fo], m.albedo[F]);
    EXPECT_EQ(s.mesh->specular[fo], m.specular[F]);
    EXPECT_EQ(s.mesh->sggx[fo], m.sggx[F]);
    EXPECT_EQ(s.mesh->coverage[fo], m.coverage[F]);
    EXPECT_EQ(s.mesh->material[fo], m.material[F]);
    EXPECT_EQ(s.mesh->macro[fo], m.macro[F]);
    // Same corners in the same order (from the face's halfedge): same positions, same UVs.
    auto ih = m.om().halfedge_handle(F);
    auto oh = oo.halfedge_handle(fo);
    for (int k = 0; k < 3; ++k, ih = m.om().next_halfedge_handle(ih), oh = oo.next_halfedge_handle(oh)) {
      EXPECT_EQ(oo.point(oo.to_vertex_handle(oh)), m.om().point(m.om().to_vertex_handle(ih))) << "face " << F.idx() << " corner " << k;
      EXPECT_EQ(oo.texcoord2D(oh), m.om().texcoord2D(ih)) << "face " << F.idx() << " corner " << k;
    }
    (isSub ? sub : untouched)++;
  }
  EXPECT_GT(sub, 200u);
  EXPECT_GT(untouched, 200u);
  std::cout << "untouched macro faces checked: " << untouched << ", sub-resolution faces: " << sub << "\n";
  // Sub-resolution faces are never in a collapse's weight lists.
  for (auto fid : s.rec->entryFace) EXPECT_TRUE(m.macro[TriMesh::FaceHandle(int(fid))]) << fid;
  // Record weights: c_k sum to 1, all weights in [0,1].
  for (auto& op : s.rec->ops) {
    double cs = 0;
    for (uint32_t k = 0; k < op.nL; ++k) cs += s.rec->entryWeight[op.first + k];
    if (op.nG) EXPECT_NEAR(cs, 1.0, 1e-5);
    for (uint32_t k = 0; k < op.nL + op.nG; ++k) {
      EXPECT_GE(s.rec->entryWeight[op.first + k], 0.f);
      EXPECT_LE(s.rec->entryWeight[op.first + k], 1.f);
    }
  }
}

// (4) No output edge longer than r, no flipped normal, manifold output (closed sphere: Euler = 2).
TEST(Simplify, OutputInvariants) {
  for (int variant = 0; variant < 3; ++variant) {
    Mesh m = variant == 0 ? makeSphere(4) : variant == 1 ? makeSphere(4, 0.02, 30) : makeGrid(30, 0.4, 5);
    const double e0 = maxEdge(m.om());
    const double r = 4 * e0;
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      auto s = run(m, r, pl);
      const TriMesh& oo = s.mesh->om();
      EXPECT_GT(s.st.collapses, m.faceCount() / 4) << "variant " << variant;
      // Edges that existed before may be longer than r only if untouched; here every input edge < r.
      EXPECT_LE(maxEdge(oo), r * (1 + 1e-12)) << "variant " << variant;
      for (auto f : oo.faces()) {
        auto F = TriMesh::FaceHandle(int(s.rec->outFaceSource[f.idx()]));
        Vec3 no = faceNormal(oo, f), ni = faceNormal(m.om(), F);
        EXPECT_GT(OpenMesh::dot(no, ni), 0.0) << "flipped face " << f.idx() << " variant " << variant;
        EXPECT_GT(no.norm(), 0.0);
      }
      for (auto v : oo.vertices()) EXPECT_TRUE(oo.is_manifold(v));
      if (variant < 2) {
        EXPECT_EQ(int(oo.n_vertices()) - int(oo.n_edges()) + int(oo.n_faces()), 2);
        for (auto e : oo.edges()) EXPECT_FALSE(oo.is_boundary(e));
      } else {
        EXPECT_EQ(int(oo.n_vertices()) - int(oo.n_edges()) + int(oo.n_faces()), 1);  // a disc
      }
      // The output survives a serialization round trip (every face re-adds as manifold).
      const std::string bytes = meshBytes(*s.mesh);
      ByteReader rd(bytes);
      auto back = deserializeMesh(rd);
      EXPECT_TRUE(meshBytes(*back) == bytes);
    }
  }
}

// The record's maps against an oracle built here from its collapse log alone: a union-find over the ops (each
// `from` removed once, into a `to` still alive) gives every input vertex's root; vertexMap sends a vertex where
// its root goes, one output vertex per root, at the root's last recorded position (its input position if no op
// moved it); an input face survives exactly when its corners have three distinct roots, and then its output face
// (faceMap, outFaceSource) has, corner by corner in halfedge order, the output vertices of its corners' roots.
// Sphere with grooves and a sub-resolution cap, and a jittered grid with a sub-resolution strip; both placements.
TEST(Simplify, VertexAndFaceMapsMatchCollapseLog) {
  Mesh sphere = makeSphere(4, 0.02, 20);
  for (auto f : sphere.om().faces())
    if (sphere.om().calc_face_centroid(f)[2] > 0.7) sphere.macro[f] = 0;
  Mesh grid = makeGrid(30, 0.4, 9);
  for (auto f : grid.om().faces())
    if (grid.om().calc_face_centroid(f)[1] < 0.2) grid.macro[f] = 0;
  for (Mesh* m : {&sphere, &grid})
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      const TriMesh& im = m->om();
      auto s = run(*m, 5 * maxEdge(im), pl);
      const CollapseRecord& rec = *s.rec;
      const TriMesh& oo = rec.geometry->om();
      ASSERT_GT(rec.ops.size(), 200u);
      const size_t nv = im.n_vertices(), nf = im.n_faces();
      std::vector<int64_t> parent(nv, -1);
      std::vector<Vec3> pos(nv);
      for (size_t v = 0; v < nv; ++v) pos[v] = im.point(TriMesh::VertexHandle(int(v)));
      for (const auto& op : rec.ops) {
        ASSERT_LT(op.from, nv);
        ASSERT_LT(op.to, nv);
        ASSERT_EQ(parent[op.from], -1) << "vertex " << op.from << " removed twice";
        ASSERT_EQ(parent[op.to], -1) << "collapse into the removed vertex " << op.to;
        parent[op.from] = op.to;
        pos[op.to] = Vec3(op.pos[0], op.pos[1], op.pos[2]);
      }
      auto root = [&](size_t v) { return rootOf(parent, v); };
      std::map<size_t, int32_t> outOfRoot;
      for (size_t v = 0; v < nv; ++v) {
        const size_t r = root(v);
        const int32_t o = rec.vertexMap[v];
        ASSERT_GE(o, 0);
        ASSERT_LT(size_t(o), oo.n_vertices());
        auto [it, fresh] = outOfRoot.emplace(r, o);
        ASSERT_EQ(it->second, o) << "vertex " << v << " and its root " << r << " map apart";
        if (fresh) ASSERT_EQ(oo.point(TriMesh::VertexHandle(o)), pos[r]) << "root " << r;
      }
      ASSERT_EQ(outOfRoot.size(), oo.n_vertices());
      std::set<int32_t> outs;
      for (auto& [r, o] : outOfRoot) outs.insert(o);
      ASSERT_EQ(outs.size(), oo.n_vertices()) << "two roots share an output vertex";
      size_t survivors = 0, removed = 0;
      for (size_t F = 0; F < nf; ++F) {
        auto ih = im.halfedge_handle(TriMesh::FaceHandle(int(F)));
        size_t rc[3];
        for (int k = 0; k < 3; ++k, ih = im.next_halfedge_handle(ih)) rc[k] = root(size_t(im.to_vertex_handle(ih).idx()));
        const bool distinct = rc[0] != rc[1] && rc[1] != rc[2] && rc[0] != rc[2];
        const int32_t f = rec.faceMap[F];
        ASSERT_EQ(f >= 0, distinct) << "input face " << F;
        if (f < 0) {
          ++removed;
          continue;
        }
        ++survivors;
        ASSERT_EQ(rec.outFaceSource[size_t(f)], F);
        auto oh = oo.halfedge_handle(TriMesh::FaceHandle(f));
        for (int k = 0; k < 3; ++k, oh = oo.next_halfedge_handle(oh))
          ASSERT_EQ(oo.to_vertex_handle(oh).idx(), outOfRoot[rc[k]]) << "input face " << F << " corner " << k;
      }
      EXPECT_EQ(survivors, oo.n_faces());
      EXPECT_EQ(removed, 2 * rec.ops.size());  // every collapse of an interior edge removes its two faces
    }
}

// Small closed solids with r far above their size: collapses stop before the surface degenerates. The full link
// condition (Dey et al.): besides the vertices, the links of the two endpoints must not share an edge other than
// those of the edge's own link; OpenMesh's is_collapse_ok checks the vertices only, so an edge of a tetrahedron
// passes it and collapses the solid into two coincident faces (a "pillow": zero volume, same three vertices).
// Every output face has its own vertex set and positive area, the solid keeps a positive volume (within 30% of
// the input's for the volume placement), both placements.
TEST(Simplify, SmallClosedSolidsDoNotDegenerate) {
  const double s3 = 1.0 / std::sqrt(3.0);
  const std::vector<std::pair<std::vector<Vec3>, std::vector<std::array<int, 3>>>> solids = {
      {{{s3, s3, s3}, {s3, -s3, -s3}, {-s3, s3, -s3}, {-s3, -s3, s3}}, {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}}},
      {{{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}},
       {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}}},
  };
  std::vector<std::pair<std::vector<Vec3>, std::vector<std::array<int, 3>>>> all = solids;
  {
    std::vector<Vec3> pts;
    std::vector<std::array<int, 3>> tris;
    lodgraph::test::icosphere(0, pts, tris);
    all.emplace_back(pts, tris);
  }
  for (size_t k = 0; k < all.size(); ++k) {
    Mesh m = buildMesh(all[k].first, all[k].second);
    const double v0 = signedVolume(m.om());
    ASSERT_GT(v0, 0.0) << "solid " << k;
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      auto s = run(m, 10.0, pl);
      const TriMesh& oo = s.mesh->om();
      std::set<std::array<int, 3>> sets;
      for (auto f : oo.faces()) {
        std::array<int, 3> c;
        int i = 0;
        for (auto v : oo.fv_range(f)) c[size_t(i++)] = v.idx();
        std::sort(c.begin(), c.end());
        EXPECT_TRUE(sets.insert(c).second) << "solid " << k << ": two faces on vertices " << c[0] << " " << c[1] << " " << c[2];
        EXPECT_GT(faceNormal(oo, f).norm(), 1e-9) << "solid " << k;
      }
      EXPECT_GE(oo.n_faces(), 4u) << "solid " << k;
      const double v1 = signedVolume(oo);
      EXPECT_GT(v1, 0.0) << "solid " << k << " placement " << int(pl);
      if (pl == S::Placement::Volume) EXPECT_NEAR(v1, v0, 0.3 * v0) << "solid " << k;
      if (k > 0) EXPECT_GT(s.st.collapses, 0u) << "solid " << k;  // the octahedron and icosahedron do simplify
    }
  }
}

// Resolution-based: at termination no legal collapse is left (every remaining edge re-checked with the
// loop's own quadrics and legality test), for both placements and with sub-resolution faces.
TEST(Simplify, RunsToCompletion) {
  Mesh sphere = makeSphere(4, 0.01, 25);
  Mesh grid = makeGrid(40, 0.3, 3);
  for (auto f : grid.om().faces())
    if (grid.om().calc_face_centroid(f)[0] < 0.3) grid.macro[f] = 0;
  for (Mesh* m : {&sphere, &grid})
    for (auto pl : {S::Placement::Qem, S::Placement::Volume})
      for (double r : {1.5 * maxEdge(m->om()), 5.0 * maxEdge(m->om())}) {
        Interrupter intr;
        S::Options o;
        o.resolution = r;
        o.placement = pl;
        o.verifyTermination = true;
        S::Stats st;
        S::simplifyMacroSurfaces(*m, o, intr, &st);
        EXPECT_GT(st.collapses, 100u);
        EXPECT_EQ(st.legalLeft, 0u) << "r " << r << " placement " << int(pl);
      }
}

// Termination against an oracle of its own on a flat jittered grid (z = 0), where both placements have a closed
// form: the edge midpoint when both ends are free (the quadric is w z^2: no gradient in the plane; the volume
// constraint's g is along z and its h is 0), the locked end otherwise. Every interior output edge with a free end
// is re-decided here: it is legal if, in some direction from a free end, the edge and every new edge from the
// placement are <= r, OpenMesh's is_collapse_ok holds and no moved face flips or degenerates (its normal keeps
// the sign of its z component). None may be legal. A sub-resolution strip (its vertices locked); both placements.
TEST(Simplify, NoLegalCollapseLeftOnFlatGrid) {
  Mesh grid = makeGrid(36, 0.35, 21);
  for (auto f : grid.om().faces())
    if (grid.om().calc_face_centroid(f)[0] > 0.75) grid.macro[f] = 0;
  for (double k : {2.0, 4.5})
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      const double r = k * maxEdge(grid.om());
      auto s = run(grid, r, pl);
      ASSERT_GT(s.st.collapses, 150u);
      const Mesh& out = *s.mesh;
      TriMesh om = out.om();  // own copy: is_collapse_ok needs a mutable mesh only for its status bits
      auto locked = [&](TriMesh::VertexHandle v) {
        if (om.is_boundary(v)) return true;
        for (auto f : om.vf_range(v))
          if (!out.macro[f]) return true;
        return false;
      };
      size_t candidates = 0;
      auto legal = [&](TriMesh::HalfedgeHandle h) {  // collapse from(h) into to(h)
        const auto from = om.from_vertex_handle(h), to = om.to_vertex_handle(h);
        if (locked(from)) return false;
        ++candidates;
        const Vec3 pf = om.point(from), pt = om.point(to);
        const Vec3 p = locked(to) ? pt : 0.5 * (pf + pt);
        if ((pf - pt).norm() > r) return false;
        if (!om.is_collapse_ok(h)) return false;
        const auto fl = om.face_handle(h), fr = om.face_handle(om.opposite_halfedge_handle(h));
        for (auto v : {from, to}) {
          if (v == to && p == pt) break;  // `to` does not move: its edges and faces stay as they are
          for (auto u : om.vv_range(v))
            if (u != from && u != to && (p - om.point(u)).norm() > r) return false;
          for (auto f : om.vf_range(v)) {
            if (f == fl || f == fr) continue;
            Vec3 c[3];
            int i = 0;
            for (auto w : om.fv_range(f)) c[i++] = w == v ? p : om.point(w);
            const double zNew = OpenMesh::cross(c[1] - c[0], c[2] - c[0])[2];
            const double zOld = faceNormal(om, f)[2];
            if (!(zNew * zOld > 0) || !(std::abs(zNew) > 1e-12 * std::abs(zOld))) return false;
          }
        }
        return true;
      };
      for (auto e : om.edges()) {
        if (om.is_boundary(e)) continue;
        const auto h = om.halfedge_handle(e, 0);
        EXPECT_FALSE(legal(h) || legal(om.opposite_halfedge_handle(h)))
            << "edge " << om.from_vertex_handle(h).idx() << "-" << om.to_vertex_handle(h).idx() << " still collapsible, r "
            << r << " placement " << int(pl);
      }
      EXPECT_GT(candidates, 100u);
      // The closed form holds in the record: every op's position is its edge's midpoint or its locked end.
      const TriMesh& im = grid.om();
      std::vector<Vec3> P(im.n_vertices());
      for (auto v : im.vertices()) P[size_t(v.idx())] = im.point(v);
      for (const auto& op : s.rec->ops) {
        const Vec3 pos(op.pos[0], op.pos[1], op.pos[2]), mid = 0.5 * (P[op.from] + P[op.to]);
        ASSERT_TRUE(pos == mid || pos == P[op.to]) << "op " << op.from << " -> " << op.to;
        P[op.to] = pos;
      }
    }
}

// The 8-ary heap against a reference queue that finds the minimum (cost, edge id) by a linear scan: the same
// collapses in the same order, so the same record bytes. The flat grid has exact cost ties (zero QEM cost on the
// plane), so the tie break by edge id is exercised too.
TEST(Simplify, HeapEqualsLinearScanQueue) {
  Mesh sphere = makeSphere(3, 0.01, 26);
  Mesh grid = makeGrid(24, 0.0, 4);
  for (auto f : grid.om().faces())
    if (grid.om().calc_face_centroid(f)[0] < 0.25) grid.macro[f] = 0;
  auto bytes = [](const CollapseRecord& r) {
    ByteWriter w;
    serializeCollapseRecord(r, w);
    return w.bytes();
  };
  for (Mesh* m : {&sphere, &grid})
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      Interrupter intr;
      S::Options o;
      o.resolution = 4.0 * maxEdge(m->om());
      o.placement = pl;
      S::Stats st;
      const auto heap = S::simplifyMacroSurfaces(*m, o, intr, &st);
      ASSERT_GT(st.collapses, 100u);
      o.linearQueue = true;
      const auto linear = S::simplifyMacroSurfaces(*m, o, intr);
      EXPECT_EQ(bytes(*heap), bytes(*linear)) << "placement " << int(pl);
    }
}

// (5) Fig. 8: a specular sphere gets rougher with each level; grooves give anisotropic SGGX.
TEST(Simplify, SggxRoughensAndGetsAnisotropic) {
  auto spreadStats = [](const Mesh& m, double& meanSpread, double& meanAniso, double& alongMeridian) {
    meanSpread = meanAniso = alongMeridian = 0;
    double at = 0;
    for (auto f : m.om().faces()) {
      double ev[3];
      Vec3 vec[3];
      eigSym3(m.sggx[f], ev, vec);
      const double w = area(m.om(), f);
      meanSpread += w * (ev[0] + ev[1]) / (2 * ev[2]);  // ~ alpha^2 of the lobe
      meanAniso += w * ev[1] / std::max(ev[0], 1e-12);
      // Meridian direction at the face centre: e_theta.
      Vec3 c = m.om().calc_face_centroid(f).normalized();
      Vec3 eth = Vec3(c[0] * c[2], c[1] * c[2], -(c[0] * c[0] + c[1] * c[1]));
      if (eth.norm() > 1e-3) alongMeridian += w * std::abs(OpenMesh::dot(vec[1], eth.normalized()));
      at += w;
    }
    meanSpread /= at, meanAniso /= at, alongMeridian /= at;
  };
  const double alpha = 0.02;
  double smoothAniso[4] = {0, 0, 0, 0};
  for (int grooved = 0; grooved < 2; ++grooved) {
    Mesh m = grooved ? makeSphere(5, 0.01, 60) : makeSphere(5);
    for (auto f : m.om().faces()) {
      Vec3 n = faceNormal(m.om(), f).normalized();
      m.sggx[f] = surfaceSggx(n, alpha);
      m.specular[f] = {0.04f, 0.04f, 0.04f};
    }
    double sp0, an0, mer0;
    spreadStats(m, sp0, an0, mer0);
    std::shared_ptr<const Mesh> cur = std::make_shared<Mesh>(m);
    double r = 2.5 * maxEdge(m.om()), prev = sp0;
    std::cout << (grooved ? "grooved" : "smooth") << " level 0: faces " << m.faceCount() << " spread " << sp0
              << " aniso " << an0 << "\n";
    for (int level = 1; level <= 3; ++level, r *= 2) {
      auto s = run(*cur, r);
      double sp, an, mer;
      spreadStats(*s.mesh, sp, an, mer);
      std::cout << (grooved ? "grooved" : "smooth") << " level " << level << ": r " << r << " faces "
                << s.mesh->faceCount() << " spread " << sp << " aniso " << an << " meridian " << mer << "\n";
      EXPECT_GT(sp, prev * 1.05) << "level " << level << " not rougher";
      prev = sp;
      cur = s.mesh;
      if (!grooved) {
        smoothAniso[level] = an;
      } else {
        // Grooves: clearly more anisotropic than the smooth sphere at the same level, with the wide
        // tangent axis across the grooves (along the meridian; ~0.64 for an unrelated direction).
        EXPECT_GT(an, 1.5 * smoothAniso[level]) << "level " << level;
        EXPECT_GT(mer, 0.9) << "level " << level;
      }
    }
  }
}

// (6) Replay equals recompute: the record is geometry-only; replay over new attributes equals a cold run
// with them; the collapse-by-collapse application inside the loop gives the same bits as the replay of
// the (serialized) record.
TEST(Simplify, ReplayEqualsRecompute) {
  Mesh a = makeSphere(4, 0.01, 20);
  randomAttributes(a, 1);
  Mesh b = a;
  randomAttributes(b, 2);
  Interrupter intr;
  S::Options o;
  o.resolution = 0.25;
  // Inline application (each op applied to the array during the loop) is the recompute the replay must equal.
  std::vector<double> inlineA = namedChannels(a), inlineB = namedChannels(b);
  S::Stats st;
  auto recA = S::simplifyMacroSurfaces(a, o, intr, &st, &inlineA);
  ASSERT_GT(st.collapses, 1000u);
  auto recB = S::simplifyMacroSurfaces(b, o, intr, nullptr, &inlineB);
  const std::string bytesA = recordBytes(*recA);
  EXPECT_EQ(bytesA, recordBytes(*recB)) << "the record must not depend on attributes";
  ByteReader rd(bytesA);
  auto recBack = deserializeCollapseRecord(rd);
  EXPECT_EQ(recordBytes(*recBack), bytesA);
  // Inline application == replay of the deserialized record.
  auto outA = S::replayPrefilter(*recBack, a, intr);
  // Changed attributes: replay of A's record over B == the recompute on B (inline), every channel and the
  // material of every output face; and == B's own replay (bytes).
  auto replB = S::replayPrefilter(*recA, b, intr);
  size_t filtered = 0;
  for (auto f : outA->om().faces()) {
    const uint32_t F = recA->outFaceSource[f.idx()];
    ASSERT_TRUE(faceEqualsChannels(*outA, f, &inlineA[size_t(F) * S::kChannels]));
    ASSERT_TRUE(faceEqualsChannels(*replB, f, &inlineB[size_t(F) * S::kChannels]));
    ASSERT_EQ(outA->material[f], a.material[TriMesh::FaceHandle(int(F))]);
    ASSERT_EQ(replB->material[f], b.material[TriMesh::FaceHandle(int(F))]);
    filtered += !(replB->albedo[f] == b.albedo[TriMesh::FaceHandle(int(F))]);
  }
  EXPECT_GT(filtered, outA->faceCount() / 4);
  auto coldB = S::replayPrefilter(*recB, b, intr);
  EXPECT_EQ(meshBytes(*replB), meshBytes(*coldB));
  EXPECT_NE(meshBytes(*replB), meshBytes(*outA));
  // Determinism: the same input gives the same record bytes.
  EXPECT_EQ(recordBytes(*S::simplifyMacroSurfaces(a, o, intr)), bytesA);
  // A mesh with different geometry is refused.
  Mesh moved = a;
  moved.editOm().set_point(TriMesh::VertexHandle(5), moved.om().point(TriMesh::VertexHandle(5)) * 1.001);
  EXPECT_THROW(S::replayPrefilter(*recA, moved, intr), InputError);
  Mesh other = makeSphere(3);
  EXPECT_THROW(S::replayPrefilter(*recA, other, intr), InputError);
  // Corrupt records are detected.
  std::string bad = bytesA.substr(0, bytesA.size() / 2);
  ByteReader rb(bad);
  EXPECT_ANY_THROW(deserializeCollapseRecord(rb));
}

// The collapse loop derives the locked vertices from its compact structure (boundary halfedges, no face)
// instead of OpenMesh's per-vertex predicates: both must agree, on boundaries, a non-manifold vertex, an
// isolated vertex and sub-resolution faces, and no locked vertex may move or disappear.
TEST(Simplify, LockedVerticesAreOpenMeshBoundaryNonManifoldIsolatedOrSubResolution) {
  Mesh m = makeGrid(40, 0.3, 31);
  TriMesh& om = m.editOm();
  // Non-manifold vertex: a triangle hanging from the middle of the bottom boundary (a second gap).
  TriMesh::VertexHandle mid;
  for (auto v : om.vertices())
    if (std::abs(om.point(v)[0] - 0.5) < 1e-9 && om.point(v)[1] == 0.0) mid = v;
  ASSERT_TRUE(mid.is_valid());
  auto a = om.add_vertex(Vec3(0.45, -0.02, 0)), b = om.add_vertex(Vec3(0.55, -0.02, 0));
  auto f = m.addTriangle(mid, b, a);
  ASSERT_TRUE(f.is_valid());
  m.macro[f] = 1;
  om.add_vertex(Vec3(0.5, 0.5, 1.0));  // isolated
  ASSERT_FALSE(om.is_manifold(mid));
  for (auto F : om.faces()) {
    const Vec3 c = om.calc_face_centroid(F);
    if ((c - Vec3(0.7, 0.6, 0)).norm() < 0.1) m.macro[F] = 0;
  }
  std::vector<uint8_t> locked(om.n_vertices(), 0);
  for (auto v : om.vertices()) locked[v.idx()] = om.is_boundary(v) || !om.is_manifold(v) || om.is_isolated(v);
  for (auto F : om.faces())
    if (!m.macro[F])
      for (auto v : om.fv_range(F)) locked[v.idx()] = 1;
  size_t nLocked = 0;
  for (auto l : locked) nLocked += l;
  auto s = run(m, 3.5 / 40, S::Placement::Qem);
  ASSERT_GT(s.st.collapses, 300u);
  EXPECT_EQ(s.st.lockedVertices, nLocked);
  EXPECT_EQ(s.st.freeVertices, om.n_vertices() - nLocked);
  for (auto& op : s.rec->ops) ASSERT_FALSE(locked[op.from]) << "locked vertex " << op.from << " collapsed";
  for (auto v : om.vertices()) {
    if (!locked[v.idx()]) continue;
    const int32_t o = s.rec->vertexMap[v.idx()];
    ASSERT_GE(o, 0);
    EXPECT_EQ(s.mesh->om().point(TriMesh::VertexHandle(o)), om.point(v)) << "locked vertex " << v.idx() << " moved";
  }
}

// The output geometry's OpenMesh connectivity is built in bulk (not by add_face): it must be exactly what
// sequential add_face gives (deserializeMesh rebuilds it that way), halfedge by halfedge, since the next
// level's edge ids (tie breaks) depend on it. Faces in random order (add_face then has to re-link patches),
// holes (boundaries), a non-manifold vertex and a sub-resolution patch; both placements.
TEST(Simplify, OutputConnectivityEqualsAddFace) {
  const int n = 30;
  std::vector<Vec3> pts;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) pts.emplace_back(double(i) / n, double(j) / n, 0.02 * std::sin(7.0 * i / n + 3.0 * j / n));
  std::vector<std::array<int, 3>> tris = lodgraph::test::gridTrianglesWithHoles(n, 8, 20, 6, 22, 7);  // holes
  // A triangle hanging from the bottom boundary: non-manifold vertex.
  pts.emplace_back(0.48, -0.03, 0.0), pts.emplace_back(0.52, -0.03, 0.0);
  tris.push_back({15, int(pts.size()) - 1, int(pts.size()) - 2});
  std::mt19937 rng(12345);
  std::shuffle(tris.begin(), tris.end(), rng);
  Mesh m = buildMesh(pts, tris);
  ASSERT_EQ(m.om().n_faces(), tris.size());
  for (auto F : m.om().faces())
    if ((m.om().calc_face_centroid(F) - Vec3(0.7, 0.7, 0)).norm() < 0.08) m.macro[F] = 0;
  for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
    auto s = run(m, 4.0 / n, pl);
    ASSERT_GT(s.st.collapses, 200u);
    const TriMesh& a = s.rec->geometry->om();
    // The oracle: OpenMesh's own sequential add_face(c2, c0, c1) over the output faces, as the cache's
    // deserializeMesh is specified to do.
    EXPECT_TRUE(lodgraph::test::sameConnectivity(a, lodgraph::test::addFaceReference(a)));
    const std::string bytes = meshBytes(*s.rec->geometry);
    ByteReader rd(bytes);
    auto ref = deserializeMesh(rd);
    EXPECT_TRUE(lodgraph::test::sameConnectivity(a, ref->om()));
    EXPECT_EQ(meshBytes(*s.rec->geometry), meshBytes(*ref));
  }
}

// A mesh with more edges than the output pass sizes its halfedge UVs for up front (2 (F + V + 16) halfedges:
// Euler characteristic below -16; here a grid with 81 one-cell holes, chi = -80), so the UV array grows in the
// pass: every output corner has its input corner's UV, every boundary halfedge (0, 0), the connectivity is
// add_face's. Both placements.
TEST(Simplify, OutputCornerUVsOnManyHoles) {
  const int n = 37;
  std::vector<Vec3> pts;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) pts.emplace_back(double(i) / n, double(j) / n, 0.03 * std::sin(5.0 * i / n) * std::cos(4.0 * j / n));
  std::vector<std::array<int, 3>> tris;
  int holes = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if (i % 4 == 2 && j % 4 == 2) {  // isolated one-cell holes (three cells apart)
        ++holes;
        continue;
      }
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      tris.push_back({a, b, d}), tris.push_back({a, d, c});
    }
  ASSERT_EQ(holes, 81);
  Mesh m = buildMesh(pts, tris);
  {
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto h : m.om().halfedges())
      if (m.om().face_handle(h).is_valid()) m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(u(rng), u(rng)));
  }
  for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
    auto s = run(m, 2.5 / n, pl);
    ASSERT_GT(s.st.collapses, 300u);
    const TriMesh& a = s.rec->geometry->om();
    ASSERT_GT(a.n_halfedges(), 2 * (a.n_faces() + a.n_vertices() + 16));  // the growth path was taken
    EXPECT_TRUE(lodgraph::test::sameConnectivity(a, lodgraph::test::addFaceReference(a)));
    size_t boundary = 0;
    for (auto h : a.halfedges())
      if (!a.face_handle(h).is_valid()) {
        ++boundary;
        ASSERT_EQ(a.texcoord2D(h), OpenMesh::Vec2f(0.f, 0.f)) << "boundary halfedge " << h.idx();
      }
    EXPECT_GT(boundary, 4u * 81u);
    for (auto f : a.faces()) {
      auto h = a.halfedge_handle(f);
      for (int k = 0; k < 3; ++k, h = a.next_halfedge_handle(h)) {
        const uint32_t src = 3 * s.rec->outFaceSource[size_t(f.idx())] + uint32_t(k);
        const auto ih = inputCorner(m.om(), src);
        ASSERT_EQ(a.texcoord2D(h), m.om().texcoord2D(ih)) << "face " << f.idx() << " corner " << k;
        // The same corner: its vertex is the input corner's, mapped.
        ASSERT_EQ(a.to_vertex_handle(h).idx(), s.rec->vertexMap[size_t(m.om().to_vertex_handle(ih).idx())])
            << "face " << f.idx() << " corner " << k;
      }
    }
  }
}

// The Simplify node replays over its own input without re-hashing it: same bytes as the checked replay.
TEST(Simplify, ReplayOnInputEqualsCheckedReplay) {
  Mesh m = makeSphere(4, 0.01, 20);
  randomAttributes(m, 7);
  {  // distinct per-corner UVs (the on-input replay keeps the record's own corner UVs instead of re-reading them)
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto h : m.om().halfedges()) m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(u(rng), u(rng)));
  }
  Interrupter intr;
  for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
    S::Options o;
    o.resolution = 0.25;
    o.placement = pl;
    auto rec = S::simplifyMacroSurfaces(m, o, intr);
    ASSERT_GT(rec->ops.size(), 1000u);
    const auto onInput = S::replayPrefilterOnInput(*rec, m, intr);
    EXPECT_EQ(meshBytes(*onInput), meshBytes(*S::replayPrefilter(*rec, m, intr)));
    // Every output corner has the UV of the input corner it comes from.
    for (auto f : onInput->om().faces()) {
      auto h = onInput->om().halfedge_handle(f);
      for (int k = 0; k < 3; ++k, h = onInput->om().next_halfedge_handle(h)) {
        const uint32_t src = 3 * rec->outFaceSource[size_t(f.idx())] + uint32_t(k);
        const auto ih = inputCorner(m.om(), src);
        ASSERT_EQ(onInput->om().texcoord2D(h), m.om().texcoord2D(ih));
      }
    }
    Mesh other = makeSphere(3);
    EXPECT_THROW(S::replayPrefilterOnInput(*rec, other, intr), InputError);
  }
  // No collapse at all (r below every edge): the output is the input's geometry and attributes.
  S::Options o;
  o.resolution = 1e-4;
  auto rec = S::simplifyMacroSurfaces(m, o, intr);
  ASSERT_EQ(rec->ops.size(), 0u);
  auto out = S::replayPrefilter(*rec, m, intr);
  ASSERT_EQ(out->om().n_faces(), m.om().n_faces());
  // ... and shares the input's attribute columns (no copy); writing one afterwards leaves the input alone.
  EXPECT_TRUE(out->albedo.sharesWith(m.albedo));
  EXPECT_TRUE(out->sggx.sharesWith(m.sggx));
  EXPECT_TRUE(out->material.sharesWith(m.material));
  {
    const Rgb before = m.albedo[size_t(0)];
    m.albedo[size_t(0)] = {9.f, 9.f, 9.f};  // the input's column makes its values its own first
    EXPECT_FALSE(out->albedo.sharesWith(m.albedo));
    EXPECT_EQ(out->albedo[size_t(0)], before);
    m.albedo[size_t(0)] = before;
  }
  for (auto F : m.om().faces()) {
    const auto f = TriMesh::FaceHandle(rec->faceMap[F.idx()]);
    ASSERT_EQ(out->albedo[f], m.albedo[F]);
    ASSERT_EQ(out->sggx[f], m.sggx[F]);
    ASSERT_EQ(out->coverage[f], m.coverage[F]);
  }
}

namespace {
// Two replay plans equal in every field.
bool samePlan(const ReplayPlan& a, const ReplayPlan& b) {
  if (a.rowFace != b.rowFace || a.entryRow != b.entryRow || a.identity != b.identity) return false;
  if (a.segments.size() != b.segments.size()) return false;
  for (size_t i = 0; i < a.segments.size(); ++i)
    if (a.segments[i].in != b.segments[i].in || a.segments[i].len != b.segments[i].len ||
        a.segments[i].row != b.segments[i].row)
      return false;
  return true;
}
}  // namespace

// The replay plan (derived from the record, never serialized) against an oracle computed here from the record's
// own arrays: rows = the distinct entry faces in order of first use, entry -> row consistent, segments that expand
// to outFaceSource with runs only over unfiltered, consecutive input faces and one segment per filtered face;
// the plan of a deserialized record equals the one built at simplification; a replay without a plan (built on the
// fly) and with it give the same bytes; the identity flag is set exactly for the no-collapse record.
TEST(Simplify, ReplayPlanMatchesRecord) {
  Mesh m = makeGrid(40, 0.3, 5);
  randomAttributes(m, 9);
  for (auto f : m.om().faces()) m.macro[f] = m.om().calc_face_centroid(f)[0] < 0.6 ? 1 : 0;  // a locked band too
  Interrupter intr;
  S::Options o;
  o.resolution = 3.5 / 40;
  auto rec = S::simplifyMacroSurfaces(m, o, intr);
  ASSERT_GT(rec->ops.size(), 100u);
  ASSERT_TRUE(rec->plan);
  const ReplayPlan& plan = *rec->plan;
  std::vector<uint32_t> rows;
  std::map<uint32_t, uint32_t> rowOf;
  for (uint32_t F : rec->entryFace)
    if (rowOf.emplace(F, uint32_t(rows.size())).second) rows.push_back(F);
  EXPECT_EQ(plan.rowFace, rows);
  ASSERT_EQ(plan.entryRow.size(), rec->entryFace.size());
  for (size_t i = 0; i < rec->entryFace.size(); ++i) ASSERT_EQ(plan.entryRow[i], rowOf.at(rec->entryFace[i]));
  std::vector<uint32_t> expanded;
  size_t runs = 0, filtered = 0;
  for (const auto& sg : plan.segments) {
    if (sg.len == 0) {
      ASSERT_TRUE(rowOf.count(sg.in));
      ASSERT_EQ(sg.row, rowOf.at(sg.in));
      expanded.push_back(sg.in), ++filtered;
      continue;
    }
    ++runs;
    for (uint32_t k = 0; k < sg.len; ++k) {
      ASSERT_FALSE(rowOf.count(sg.in + k));
      expanded.push_back(sg.in + k);
    }
  }
  EXPECT_EQ(expanded, rec->outFaceSource);
  EXPECT_GT(runs, 0u);
  EXPECT_GT(filtered, 0u);
  EXPECT_LT(runs, rec->outFaceSource.size() / 4);  // maximal runs: far fewer than faces on this mesh
  EXPECT_FALSE(plan.identity);
  // Deserialized: the same plan.
  const std::string bytes = recordBytes(*rec);
  ByteReader rd(bytes);
  auto back = deserializeCollapseRecord(rd);
  ASSERT_TRUE(back->plan);
  EXPECT_TRUE(samePlan(*back->plan, plan));
  // Without a plan: the replay builds one itself, same bytes.
  CollapseRecord bare = *rec;
  bare.plan.reset();
  EXPECT_EQ(meshBytes(*S::replayPrefilter(bare, m, intr)), meshBytes(*S::replayPrefilter(*rec, m, intr)));
  // No collapse: identity.
  o.resolution = 1e-4;
  auto none = S::simplifyMacroSurfaces(m, o, intr);
  ASSERT_EQ(none->ops.size(), 0u);
  EXPECT_TRUE(none->plan->identity);
  EXPECT_TRUE(none->plan->rowFace.empty());
}

// The Simplifier hashes an unhashed input in its corner pass and memoizes the hashes on the input's topology (so a
// replay over a mesh sharing it checks for free); they equal the hashes by definition (computed on a copy of the
// topology), and a memoized input (hashing skipped) gives the same record bytes.
TEST(Simplify, MemoizesInputHashesAndSkipsHashingWhenMemoized) {
  Mesh m = makeSphere(4, 0.01, 20);
  Interrupter intr;
  S::Options o;
  o.resolution = 0.25;
  TopologyHashes memo;
  ASSERT_FALSE(m.memoizedTopologyHashes(&memo));
  auto rec = S::simplifyMacroSurfaces(m, o, intr);
  ASSERT_TRUE(m.memoizedTopologyHashes(&memo));
  Mesh fresh = m;
  fresh.editOm();  // a topology of its own: copied, without the memo
  TopologyHashes unused;
  ASSERT_FALSE(fresh.sharesTopologyWith(m));
  ASSERT_FALSE(fresh.memoizedTopologyHashes(&unused));
  const TopologyHashes byDefinition = fresh.topologyHashes();
  EXPECT_EQ(memo, byDefinition);
  EXPECT_EQ(rec->inGeometry, byDefinition.geometry);
  EXPECT_EQ(rec->inUv, byDefinition.uv);
  auto bytes = [](const CollapseRecord& r) {
    ByteWriter w;
    serializeCollapseRecord(r, w);
    return w.bytes();
  };
  auto again = S::simplifyMacroSurfaces(m, o, intr);  // memoized input: the hasher is skipped
  EXPECT_EQ(bytes(*again), bytes(*rec));
  // A wrong memo is what the record then carries (the memo is trusted, as documented): the skip path is real.
  Mesh lied = fresh;
  TopologyHashes wrong = byDefinition;
  wrong.geometry = Hash128{};
  lied.memoizeTopologyHashes(wrong);
  EXPECT_EQ(S::simplifyMacroSurfaces(lied, o, intr)->inGeometry, Hash128{});
  // A face count that is not a multiple of the corner pass's block (1,024 faces): 1,280, with distinct UVs.
  Mesh odd = makeSphere(3, 0.01, 20);
  ASSERT_EQ(odd.faceCount(), 1280u);
  for (auto h : odd.om().halfedges()) odd.editOm().set_texcoord2D(h, {float(h.idx()) * 1e-3f, 0.5f});
  S::simplifyMacroSurfaces(odd, o, intr);
  TopologyHashes oddMemo;
  ASSERT_TRUE(odd.memoizedTopologyHashes(&oddMemo));
  Mesh oddFresh = odd;
  oddFresh.editOm();
  EXPECT_EQ(oddMemo, oddFresh.topologyHashes());
}

// The replay's output shares the record geometry's topology (no copy) when the attributed mesh has the
// record's corner UVs; with other UVs on the same geometry (a UV edit) the output gets its own topology with
// those UVs, and the record is left as it was. The record carries both input hashes.
TEST(Simplify, ReplaySharesRecordTopologyUnlessUVsDiffer) {
  Mesh m = makeSphere(4, 0.01, 20);
  randomAttributes(m, 5);
  Interrupter intr;
  S::Options o;
  o.resolution = 0.25;
  auto rec = S::simplifyMacroSurfaces(m, o, intr);
  ASSERT_GT(rec->ops.size(), 1000u);
  EXPECT_EQ(rec->inGeometry, m.topologyHashes().geometry);
  EXPECT_EQ(rec->inUv, m.topologyHashes().uv);
  const auto out = S::replayPrefilter(*rec, m, intr);
  EXPECT_TRUE(out->sharesTopologyWith(*rec->geometry));
  EXPECT_FALSE(out->albedo.sharesWith(m.albedo));  // collapses: filtered columns of its own
  EXPECT_TRUE(S::replayPrefilterOnInput(*rec, m, intr)->sharesTopologyWith(*rec->geometry));
  // Baking-like edits (attributes only) keep the input's topology and its memoized hashes.
  Mesh rebaked = m;
  randomAttributes(rebaked, 6);
  EXPECT_TRUE(rebaked.sharesTopologyWith(m));
  EXPECT_TRUE(S::replayPrefilter(*rec, rebaked, intr)->sharesTopologyWith(*rec->geometry));
  // UV edit: same geometry, other corner UVs.
  Mesh uvEdit = m;
  {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    TriMesh& om = uvEdit.editOm();
    for (auto h : om.halfedges()) om.set_texcoord2D(h, OpenMesh::Vec2f(u(rng), u(rng)));
  }
  const std::string recordBytes = [&] {
    ByteWriter w;
    serializeCollapseRecord(*rec, w);
    return w.bytes();
  }();
  const auto edited = S::replayPrefilter(*rec, uvEdit, intr);
  EXPECT_FALSE(edited->sharesTopologyWith(*rec->geometry));
  // Its own topology for the UVs, the connectivity the record's: still canonical, as the record's is.
  EXPECT_TRUE(rec->geometry->connectivityIsCanonical());
  EXPECT_TRUE(edited->connectivityIsCanonical());
  ASSERT_EQ(edited->faceCount(), out->faceCount());
  EXPECT_EQ(edited->albedo, out->albedo);
  EXPECT_EQ(edited->sggx, out->sggx);
  const TriMesh& eo = edited->om();
  const TriMesh& go = rec->geometry->om();
  size_t changed = 0;
  for (auto f : eo.faces()) {
    auto h = eo.halfedge_handle(f), g = go.halfedge_handle(f);
    for (int k = 0; k < 3; ++k, h = eo.next_halfedge_handle(h), g = go.next_halfedge_handle(g)) {
      ASSERT_EQ(eo.to_vertex_handle(h), go.to_vertex_handle(g));
      ASSERT_EQ(eo.point(eo.to_vertex_handle(h)), go.point(go.to_vertex_handle(g)));
      const uint32_t src = 3 * rec->outFaceSource[size_t(f.idx())] + uint32_t(k);
      const auto ih = inputCorner(uvEdit.om(), src);
      ASSERT_EQ(eo.texcoord2D(h), uvEdit.om().texcoord2D(ih));
      changed += !(eo.texcoord2D(h) == go.texcoord2D(g));
    }
  }
  EXPECT_GT(changed, eo.n_faces());  // the edit reached the output
  ByteWriter w;
  serializeCollapseRecord(*rec, w);
  EXPECT_EQ(w.bytes(), recordBytes);  // the shared record geometry was not written through
}

TEST(Simplify, BadParams) {
  Mesh m = makeSphere(1);
  Interrupter intr;
  S::Options o;
  o.resolution = 0;
  EXPECT_THROW(S::simplifyMacroSurfaces(m, o, intr), ParamError);
  o.resolution = std::nan("");
  EXPECT_THROW(S::simplifyMacroSurfaces(m, o, intr), ParamError);
  // A non-finite coordinate (NaN, +inf, -inf, in each component, on nine vertices) is refused naming the vertex; the
  // smallest subnormals are accepted (the check reads the exponent bits).
  o.resolution = 1;
  const int nv = int(m.vertexCount());
  const double inf = std::numeric_limits<double>::infinity();
  int i = 0;
  for (double x : {std::nan(""), inf, -inf})
    for (int comp = 0; comp < 3; ++comp, ++i) {
      Mesh bad = m;
      const int v = (7 * i + 3) % nv;
      Vec3 p = bad.om().point(TriMesh::VertexHandle(v));
      p[comp] = x;
      bad.editOm().set_point(TriMesh::VertexHandle(v), p);
      try {
        S::simplifyMacroSurfaces(bad, o, intr);
        ADD_FAILURE() << "non-finite vertex " << v << " accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("vertex " + std::to_string(v) + " has a non-finite position"), std::string::npos)
            << e.what();
      }
    }
  for (double x : {std::numeric_limits<double>::denorm_min(), -std::numeric_limits<double>::denorm_min()}) {
    Mesh fine = m;
    Vec3 p = fine.om().point(TriMesh::VertexHandle(1));
    p[1] = x;
    fine.editOm().set_point(TriMesh::VertexHandle(1), p);
    EXPECT_NO_THROW(S::simplifyMacroSurfaces(fine, o, intr));
  }
  // A deleted (not garbage-collected) face is refused with a located error (OpenMesh's face iterators skip it).
  Mesh holed = m;
  holed.editOm().delete_face(TriMesh::FaceHandle(3), false);
  try {
    S::simplifyMacroSurfaces(holed, o, intr);
    ADD_FAILURE() << "deleted face accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("deleted"), std::string::npos) << e.what();
  }
  // So is a deleted vertex (an isolated one: its deletion touches no face); other status bits are not refusals.
  Mesh extra = m;
  TriMesh& eo = extra.editOm();
  const auto iso = eo.add_vertex(TriMesh::Point(0, 0, 0));
  extra.resizeAttributes();
  for (auto v : eo.vertices()) eo.status(v).set_selected(true), eo.status(v).set_tagged(true);
  for (auto f : eo.faces()) eo.status(f).set_feature(true);
  EXPECT_NO_THROW(S::simplifyMacroSurfaces(extra, o, intr));
  eo.delete_vertex(iso, false);
  ASSERT_TRUE(eo.status(iso).deleted());
  try {
    S::simplifyMacroSurfaces(extra, o, intr);
    ADD_FAILURE() << "deleted vertex accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("deleted"), std::string::npos) << e.what();
  }
}

// Volume change of a closed sphere over 4 levels (r doubling) for both placements (issue 5: the
// default placement is chosen from these numbers). QEM placement shrinks convex shapes (every
// collapse cuts a corner); the Lindstrom-Turk constraint keeps each collapse volume-neutral.
TEST(Simplify, VolumeChangeSphereQemVsVolume) {
  Mesh m = makeSphere(5);
  const double v0 = signedVolume(m.om());
  const double r0 = 2.0 * maxEdge(m.om());
  double errQ[5] = {}, errV[5] = {};
  for (int pl = 0; pl < 2; ++pl) {
    std::shared_ptr<const Mesh> cur = std::make_shared<Mesh>(m);
    double r = r0;
    for (int level = 1; level <= 4; ++level, r *= 2) {
      auto s = run(*cur, r, pl ? S::Placement::Volume : S::Placement::Qem);
      const double dv = (signedVolume(s.mesh->om()) - v0) / v0;
      (pl ? errV : errQ)[level] = dv;
      std::cout << (pl ? "volume" : "qem") << " level " << level << " r " << r << " faces " << s.mesh->faceCount()
                << " dV/V " << dv << "\n";
      cur = s.mesh;
    }
  }
  for (int level = 1; level <= 4; ++level) {
    EXPECT_LT(errQ[level], 0.0) << "QEM is expected to shrink a convex surface";
    EXPECT_LT(std::abs(errV[level]), std::abs(errQ[level])) << "level " << level;
    EXPECT_LT(std::abs(errV[level]), 1e-6) << "volume placement must be volume-neutral on a closed sphere";
  }
}

// QEM placement against the quadrics built here from the input faces (plane of each face, weighted by its area,
// summed over a vertex's faces): for every collapse whose endpoints no earlier collapse touched (so their quadrics
// are still the input's), the position is no worse than the midpoint (it minimises Q + eps |x - m|^2, so
// Q(pos) <= Q(m)), and on the unit sphere it lies outside the chord: further from the centre than the midpoint,
// with a clearly lower error for nearly all. Fails if the QEM branch falls back to the midpoint or an endpoint.
TEST(Simplify, QemPlacementMinimisesInputQuadric) {
  Mesh m = makeSphere(4);
  const TriMesh& im = m.om();
  auto quadric = [&](size_t v, const Vec3& x) {
    double q = 0;
    for (auto f : im.vf_range(TriMesh::VertexHandle(int(v)))) {
      const Vec3 nn = faceNormal(im, f);
      const Vec3 n = nn / nn.norm();
      const double d = -OpenMesh::dot(n, im.point(im.to_vertex_handle(im.halfedge_handle(f))));
      const double e = OpenMesh::dot(n, x) + d;
      q += 0.5 * nn.norm() * e * e;
    }
    return q;
  };
  auto s = run(m, 3 * maxEdge(im), S::Placement::Qem);
  std::vector<uint8_t> touched(im.n_vertices(), 0);
  size_t checked = 0, outward = 0, better = 0;
  for (const auto& op : s.rec->ops) {
    if (!touched[op.from] && !touched[op.to]) {
      const Vec3 pos(op.pos[0], op.pos[1], op.pos[2]);
      const Vec3 a = im.point(TriMesh::VertexHandle(int(op.from))), b = im.point(TriMesh::VertexHandle(int(op.to)));
      const Vec3 mid = 0.5 * (a + b);
      const double qp = quadric(op.from, pos) + quadric(op.to, pos), qm = quadric(op.from, mid) + quadric(op.to, mid);
      ASSERT_LE(qp, qm * (1 + 1e-9) + 1e-300) << "op " << op.from << " -> " << op.to;
      ++checked;
      outward += pos.norm() > mid.norm();
      better += qp < 0.5 * qm;
    }
    touched[op.from] = touched[op.to] = 1;
  }
  ASSERT_GT(checked, 200u);
  EXPECT_GT(outward, checked * 95 / 100);
  EXPECT_GT(better, checked * 95 / 100);
}

// Node level: Simplify's `mesh` output equals PrefilterReplay(record, same mesh) byte for byte, and the
// replay of the record over new attributes equals Simplify run cold on them (through the node tables).
namespace {
struct MockCtx : ComputeContext {
  std::string id = "n";
  Json p;
  std::map<std::string, Value> in, out;
  Interrupter intr;
  struct L : NodeLog {
    void info(const std::string&) override {}
    void warn(const std::string&) override {}
  } lg;
  const std::string& nodeId() const override { return id; }
  const Json& params() const override { return p; }
  Value inputValue(const std::string& port) override { return in.count(port) ? in[port] : Value{}; }
  void setOutput(const std::string& port, Value v) override { out[port] = v; }
  Interrupter& interrupter() override { return intr; }
  NodeLog& log() override { return lg; }
  int threads() const override { return 1; }
};
Value meshValue(const Mesh& m) {
  return Value{ValueTypeRegistry::instance().find(typeid(Mesh)), std::make_shared<Mesh>(m)};
}
}  // namespace

TEST(Simplify, NodesReplayEqualsSimplify) {
  const NodeType* simp = NodeRegistry::instance().find("Simplify");
  const NodeType* repl = NodeRegistry::instance().find("PrefilterReplay");
  ASSERT_TRUE(simp && repl);
  ASSERT_TRUE(simp->param("resolution")->required());
  Mesh a = makeSphere(4, 0.01, 20);
  randomAttributes(a, 31);
  Mesh b = a;
  randomAttributes(b, 32);
  auto runSimplify = [&](const Mesh& m, const char* placement = "volume") {
    MockCtx c;
    c.p = {{"resolution", 0.2}, {"placement", placement}, {"max_error", 0.0}};
    c.in["mesh"] = meshValue(m);
    simp->compute(c);
    return c.out;
  };
  auto outA = runSimplify(a), outB = runSimplify(b);
  ASSERT_TRUE(outA.count("mesh") && outA.count("record") && outA.count("stats"));
  MockCtx r;
  r.in["record"] = outA["record"];
  r.in["mesh"] = meshValue(b);
  repl->compute(r);
  EXPECT_TRUE(meshBytes(*r.out["mesh"].as<Mesh>()) == meshBytes(*outB["mesh"].as<Mesh>()));
  MockCtx r2;
  r2.in["record"] = outA["record"];
  r2.in["mesh"] = meshValue(a);
  repl->compute(r2);
  EXPECT_TRUE(meshBytes(*r2.out["mesh"].as<Mesh>()) == meshBytes(*outA["mesh"].as<Mesh>()));
  EXPECT_GT(outA["stats"].as<Table>()->data.at("collapses").get<size_t>(), 500u);
  // Record bytes (through the registered serializer) do not depend on attributes.
  ByteWriter wa, wb;
  outA["record"].type->serialize(outA["record"].data.get(), wa);
  outB["record"].type->serialize(outB["record"].data.get(), wb);
  EXPECT_TRUE(wa.bytes() == wb.bytes());
  // The placement parameter reaches the simplifier: each name gives the record of that placement run directly.
  for (auto [name, pl] : {std::pair{"qem", S::Placement::Qem}, std::pair{"volume", S::Placement::Volume}}) {
    auto outP = runSimplify(a, name);
    Interrupter intr;
    S::Options o;
    o.resolution = 0.2;
    o.placement = pl;
    ByteWriter wp;
    outP["record"].type->serialize(outP["record"].data.get(), wp);
    EXPECT_EQ(wp.bytes(), recordBytes(*S::simplifyMacroSurfaces(a, o, intr))) << name;
    EXPECT_EQ(wp.bytes() == wa.bytes(), pl == S::Placement::Volume) << name;
  }
}

// Same inputs -> same bytes whether the input mesh was built by a reader (add_face(a, b, c)) or loaded
// from the cache (deserializeMesh re-adds faces as add_face(c, a, b): other edge numbering). Symmetric
// meshes have exact cost ties, so the tie break must not depend on the kernel's edge numbering.
TEST(Simplify, IndependentOfInputEdgeNumbering) {
  for (int variant = 0; variant < 2; ++variant) {
    Mesh m = variant == 0 ? makeSphere(4) : makeGrid(30, 0.0, 1);
    for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
      const std::string bytes = meshBytes(m);
      ByteReader rd(bytes);
      auto loaded = deserializeMesh(rd);
      ASSERT_EQ(meshBytes(*loaded), bytes);
      Interrupter intr;
      S::Options o;
      o.resolution = 6.0 * maxEdge(m.om());
      o.placement = pl;
      auto a = S::simplifyMacroSurfaces(m, o, intr);
      auto b = S::simplifyMacroSurfaces(*loaded, o, intr);
      EXPECT_GT(a->ops.size(), 100u);
      EXPECT_TRUE(recordBytes(*a) == recordBytes(*b)) << "variant " << variant << " placement " << int(pl);
      EXPECT_TRUE(meshBytes(*S::replayPrefilter(*a, m, intr)) == meshBytes(*S::replayPrefilter(*b, *loaded, intr)));
    }
  }
}

namespace {
// Faces of `in` in connected components (through shared vertices) none of whose faces the record removed: the
// faces the Simplifier may copy from a canonical input.
size_t facesInUntouchedComponents(const TriMesh& in, const CollapseRecord& rec) {
  const std::vector<int> comp = lodgraph::test::vertexComponents(in);
  auto find = [&](int v) { return comp[size_t(v)]; };
  std::vector<char> touched(comp.size(), 0);
  for (auto f : in.faces())
    if (rec.faceMap[size_t(f.idx())] < 0) touched[size_t(find(in.fv_range(f).begin()->idx()))] = 1;
  size_t n = 0;
  for (auto f : in.faces()) n += !touched[size_t(find(in.fv_range(f).begin()->idx()))];
  return n;
}

// Simplify on a canonical input (copying its untouched components where its heuristic says so, and with the copy
// forced: exactly the faces of the untouched components copied) against the same input without the flag
// (everything rebuilt by add_face's sequence): the same record, the same output bytes and the same
// connectivity record for record (meshBytes holds the corners; sameConnectivity also the edge and halfedge
// numbering, next/prev links and vertex halfedges that the next level's edge ids depend on). The copy is taken
// for exactly the faces in components no collapse touched; the output is canonical (marked, and equal to
// add_face's sequence over its own faces). Returns the faces copied with volume placement: by the heuristic
// (auto) and forced.
struct Copied {
  size_t autoFaces = 0, forcedFaces = 0;
};
Copied expectCopyEqualsRebuild(const Mesh& canonical, double r, const std::string& what) {
  Copied out;
  EXPECT_TRUE(canonical.connectivityIsCanonical()) << what;
  Mesh plain(canonical);
  plain.editOm();
  EXPECT_FALSE(plain.connectivityIsCanonical()) << what;
  for (auto pl : {S::Placement::Qem, S::Placement::Volume}) {
    Interrupter intr;
    S::Options o;
    o.resolution = r;
    o.placement = pl;
    S::Stats sa, sb, sc;
    auto a = S::simplifyMacroSurfaces(canonical, o, intr, &sa);
    auto b = S::simplifyMacroSurfaces(plain, o, intr, &sb);
    o.alwaysCopyUntouched = true;
    auto c = S::simplifyMacroSurfaces(canonical, o, intr, &sc);
    // The input pass through OpenMesh's accessors instead of the kernel's plain records: the same record.
    S::Options acc = o;
    acc.alwaysCopyUntouched = false, acc.kernelAccessors = true;
    EXPECT_TRUE(recordBytes(*S::simplifyMacroSurfaces(canonical, acc, intr)) == recordBytes(*a)) << what;
    const std::string label = what + (pl == S::Placement::Qem ? " qem" : " volume");
    EXPECT_GT(sa.collapses, 0u) << label;
    EXPECT_EQ(sb.copiedFaces, 0u) << label;
    // All of them, or none where the Simplifier does not try (its loop region is most of the mesh); forced: all.
    const size_t untouched = facesInUntouchedComponents(canonical.om(), *a);
    EXPECT_TRUE(sa.copiedFaces == untouched || sa.copiedFaces == 0) << label << ": " << sa.copiedFaces << " of " << untouched;
    EXPECT_EQ(sc.copiedFaces, untouched) << label;
    for (const auto* x : {&a, &c}) {
      EXPECT_TRUE(recordBytes(**x) == recordBytes(*b)) << label;
      // The plan built with the copied runs as whole segments (buildReplayPlan's run hint) is the face-by-face one.
      EXPECT_TRUE((*x)->plan && b->plan && samePlan(*(*x)->plan, *b->plan)) << label;
      EXPECT_TRUE(samePlan(*(*x)->plan, *buildReplayPlan(**x))) << label;
      EXPECT_TRUE(lodgraph::test::sameConnectivity((*x)->geometry->om(), b->geometry->om())) << label;
      EXPECT_TRUE(lodgraph::test::meshBytes(*(*x)->geometry) == lodgraph::test::meshBytes(*b->geometry)) << label;
    }
    EXPECT_TRUE(a->geometry->connectivityIsCanonical() && b->geometry->connectivityIsCanonical()) << label;
    EXPECT_TRUE(lodgraph::test::sameConnectivity(a->geometry->om(), lodgraph::test::addFaceReference(a->geometry->om())))
        << label;
    if (pl == S::Placement::Volume) out = {sa.copiedFaces, sc.copiedFaces};
  }
  return out;
}
}  // namespace

// Components interleaved in face order (round robin over their face lists): two collapsible grids (one with a
// hole), leaf-like quads (every vertex on the boundary: locked), a sub-resolution patch (locked), a bowtie (two
// fans on one vertex) and a hanging triangle, an isolated vertex. The mesh loaded from the cache is canonical
// (deserializeMesh marks it); the copy of the untouched components gives what the full rebuild gives, over two
// levels (the first level's output, canonical, as the next input).
TEST(Simplify, CopiesUntouchedComponentsOfCanonicalInput) {
  std::vector<Vec3> pts;
  std::vector<std::vector<std::array<int, 3>>> comps;
  auto grid = [&](int n, Vec3 o, double size, bool hole) {
    const int base = int(pts.size());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i)
        pts.push_back(o + Vec3(size * i / n, size * j / n, 0.03 * size * std::sin(3.0 * i / n + 2.0 * j / n)));
    auto tris = hole ? lodgraph::test::gridTrianglesWithHoles(n, n / 2, n / 2, 3, -1, -1)
                     : lodgraph::test::gridTrianglesWithHoles(n, -100, -100, 0, -1, -1);
    for (auto& t : tris)
      for (int& c : t) c += base;
    comps.push_back(tris);
  };
  grid(16, Vec3(0, 0, 0), 1.0, true);
  for (int q = 0; q < 400; ++q) grid(1, Vec3(2.0 + 0.3 * (q % 20), 0.3 * (q / 20), 0.1 * (q % 7)), 0.2, false);  // leaves
  grid(6, Vec3(0, 2, 0), 0.6, false);  // made sub-resolution below
  const size_t subComp = comps.size() - 1;
  {
    const int b = int(pts.size());  // bowtie: two triangles sharing vertex b, then one hanging off the first
    for (Vec3 p : {Vec3(5, 5, 0), Vec3(5.2, 5, 0), Vec3(5, 5.2, 0), Vec3(4.8, 5, 0), Vec3(5, 4.8, 0), Vec3(5.3, 5.2, 0)})
      pts.push_back(p);
    comps.push_back({{b, b + 1, b + 2}, {b, b + 3, b + 4}, {b + 1, b + 5, b + 2}});
  }
  pts.emplace_back(9, 9, 9);  // isolated
  grid(12, Vec3(0, -2, 0.5), 0.8, false);
  std::vector<std::array<int, 3>> tris;
  std::vector<size_t> compOf;
  for (size_t k = 0, left = 1; left;) {  // round robin
    left = 0;
    for (size_t c = 0; c < comps.size(); ++c)
      if (k < comps[c].size()) tris.push_back(comps[c][k]), compOf.push_back(c), ++left;
    ++k;
  }
  Mesh m = buildMesh(pts, tris);
  ASSERT_EQ(m.faceCount(), tris.size());
  for (size_t f = 0; f < tris.size(); ++f) m.macro[f] = compOf[f] == subComp ? 0 : 1;
  {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto h : m.om().halfedges())
      if (m.om().face_handle(h).is_valid()) m.editOm().set_texcoord2D(h, OpenMesh::Vec2f(u(rng), u(rng)));
  }
  const std::string bytes = lodgraph::test::meshBytes(m);
  ByteReader rd(bytes);
  auto loaded = deserializeMesh(rd);
  EXPECT_TRUE(lodgraph::test::sameConnectivity(loaded->om(), lodgraph::test::addFaceReference(loaded->om())));
  // Mostly untouched faces: the heuristic copies (the same count as forced).
  Copied copied = expectCopyEqualsRebuild(*loaded, 0.2, "components");
  EXPECT_GT(copied.forcedFaces, 800u + 6 * 6 * 2 + 3 - 1);  // at least the leaves, the sub-resolution patch and the bowtie
  EXPECT_LT(copied.forcedFaces, loaded->faceCount());
  EXPECT_EQ(copied.autoFaces, copied.forcedFaces);
  auto level1 = run(*loaded, 0.2);
  copied = expectCopyEqualsRebuild(*level1.rec->geometry, 0.4, "components, level 2");
  EXPECT_GT(copied.forcedFaces, 800u);
  EXPECT_EQ(copied.autoFaces, copied.forcedFaces);
}

// The shared assets as read (the reader's sequential add_face: canonical, checked against add_face's sequence)
// and their first simplified level: copy == rebuild, every face macro, r = 3% and 6% of the diagonal.
TEST(Simplify, CopiesUntouchedComponentsOfAssets) {
  LODGRAPH_REQUIRE_SHARED("assets");
  for (const char* a : {"oak_medium/oak_medium.obj", "bush_1/bush_1.obj", "trellis/trellis.obj", "spider/spider.obj",
                        "stanford_bunny/stanford-bunny.obj"}) {
    Interrupter intr;
    Mesh m = readMeshFile(lodgraph::test::assetPath(a), io::BuildOptions{}, intr).mesh;
    ASSERT_TRUE(m.connectivityIsCanonical()) << a;
    ASSERT_TRUE(lodgraph::test::sameConnectivity(m.om(), lodgraph::test::addFaceReference(m.om()))) << a;
    for (size_t f = 0; f < m.faceCount(); ++f) m.macro[f] = 1;
    auto [lo, hi] = m.bounds();
    const double r = 0.03 * (hi - lo).norm();
    const Copied copied = expectCopyEqualsRebuild(m, r, a);
    const bool foliage = std::string(a) != "stanford_bunny/stanford-bunny.obj";  // the bunny is one piece
    if (foliage) EXPECT_GT(copied.forcedFaces, m.faceCount() / 8) << a;
    // oak_medium (7 of its 5,460 components touched): the heuristic copies; the bunny (one piece, all of it in
    // the loop's region): it does not try.
    if (std::string(a) == "oak_medium/oak_medium.obj") EXPECT_EQ(copied.autoFaces, copied.forcedFaces) << a;
    if (!foliage) EXPECT_EQ(copied.autoFaces, 0u) << a;
    const Copied level2 = expectCopyEqualsRebuild(*run(m, r).rec->geometry, 2 * r, std::string(a) + " level 2");
    if (foliage) EXPECT_GT(level2.forcedFaces, 0u) << a;
  }
}
