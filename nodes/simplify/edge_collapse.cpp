// Macro-surface edge-collapse simplification + BRDF pre-filtering replay.
// Paper: Loubet & Neyret 2017, Sec. 4.1 (edge collapses, resolution-based, QEM priority, placement),
// Sec. 4.3 (eq. 4.4-4.12: pre-filtering weights and linear filtering), Appendix B (proof of eq. 4.10).
// See simplify.hpp for the policies (locking, legality, determinism).
#include "edge_collapse.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lodgraph/error.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph {

namespace {
constexpr uint32_t kRecordFormat = 1;
using Vec3 = OpenMesh::Vec3d;
using VH = TriMesh::VertexHandle;
using FH = TriMesh::FaceHandle;
using HH = TriMesh::HalfedgeHandle;
using EH = TriMesh::EdgeHandle;
}  // namespace

size_t CollapseRecord::memoryBytes() const {
  return sizeof(*this) + ops.size() * sizeof(CollapseOp) + entryFace.size() * 4 + entryWeight.size() * 4 +
         (vertexMap.size() + faceMap.size() + outFaceSource.size() + outCornerSource.size()) * 4 +
         (geometry ? geometry->memoryBytes() : 0);
}

void serializeCollapseRecord(const CollapseRecord& r, ByteWriter& w) {
  w.u32(kRecordFormat);
  w.u32(r.inVertices);
  w.u32(r.inFaces);
  w.pod(r.inGeometry);
  w.f64(r.resolution);
  w.vec(r.ops);
  w.vec(r.entryFace);
  w.vec(r.entryWeight);
  w.vec(r.vertexMap);
  w.vec(r.faceMap);
  w.vec(r.outFaceSource);
  w.vec(r.outCornerSource);
  if (!r.geometry) throw ComputeError("CollapseRecord without geometry cannot be serialized");
  serializeMesh(*r.geometry, w);
}

std::shared_ptr<const CollapseRecord> deserializeCollapseRecord(ByteReader& rd) {
  auto bad = [](const std::string& what) { return std::runtime_error("corrupt CollapseRecord: " + what); };
  if (rd.u32() != kRecordFormat) throw bad("unsupported format");
  auto r = std::make_shared<CollapseRecord>();
  r->inVertices = rd.u32();
  r->inFaces = rd.u32();
  r->inGeometry = rd.pod<Hash128>();
  r->resolution = rd.f64();
  r->ops = rd.vec<CollapseOp>();
  r->entryFace = rd.vec<uint32_t>();
  r->entryWeight = rd.vec<float>();
  r->vertexMap = rd.vec<int32_t>();
  r->faceMap = rd.vec<int32_t>();
  r->outFaceSource = rd.vec<uint32_t>();
  r->outCornerSource = rd.vec<uint32_t>();
  r->geometry = deserializeMesh(rd);
  const size_t nvo = r->geometry->om.n_vertices(), nfo = r->geometry->om.n_faces();
  if (r->entryFace.size() != r->entryWeight.size()) throw bad("entry arrays differ in size");
  if (r->vertexMap.size() != r->inVertices || r->faceMap.size() != r->inFaces) throw bad("map sizes");
  if (r->outFaceSource.size() != nfo || r->outCornerSource.size() != 3 * nfo) throw bad("output face arrays");
  for (auto& op : r->ops) {
    if (op.from >= r->inVertices || op.to >= r->inVertices) throw bad("vertex index out of range");
    if (uint64_t(op.first) + op.nL + op.nG > r->entryFace.size()) throw bad("entry range out of bounds");
  }
  for (auto f : r->entryFace)
    if (f >= r->inFaces) throw bad("face index out of range");
  for (auto v : r->vertexMap)
    if (v < 0 || size_t(v) >= nvo) throw bad("vertex map out of range");
  for (auto f : r->faceMap)
    if (f < -1 || f >= int64_t(nfo)) throw bad("face map out of range");
  for (auto f : r->outFaceSource)
    if (f >= r->inFaces) throw bad("output face source out of range");
  for (auto c : r->outCornerSource)
    if (c >= 3ull * r->inFaces) throw bad("output corner source out of range");
  return r;
}

void registerCollapseRecordType() {
  static const bool once = [] {
    registerValueType<CollapseRecord>(
        "Log of the macro-surface edge collapses of one LoD level (Sec. 4.1/4.3): per collapse the vertex pair, "
        "new position and the eq. 4.11 pre-filtering weights of the affected faces; the simplified geometry; the "
        "input->output vertex map (LoD N -> N+1, Sec. 6.2) and face map.",
        serializeCollapseRecord, deserializeCollapseRecord, [](const CollapseRecord& r) { return r.memoryBytes(); });
    return true;
  }();
  (void)once;
}

namespace simplify {

nlohmann::json Stats::toJson() const {
  return {{"input_faces", inputFaces},         {"macro_faces", macroFaces},
          {"locked_vertices", lockedVertices}, {"free_vertices", freeVertices},
          {"collapses", collapses},            {"output_faces", outputFaces},
          {"output_vertices", outputVertices}, {"rejected_length", rejectedLength},
          {"rejected_link", rejectedLink},     {"rejected_flip", rejectedFlip},
          {"rejected_error", rejectedError},   {"heap_pops", heapPops}};
}

Hash128 geometryHash(const Mesh& m) {
  const TriMesh& om = m.om;
  Hasher h;
  h.add(uint64_t(om.n_vertices()));
  if (om.n_vertices()) h.addRaw(om.points(), om.n_vertices() * sizeof(Vec3));
  std::vector<uint32_t> idx;
  idx.reserve(om.n_faces() * 3);
  for (auto f : om.faces()) {
    auto he = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k) {
      idx.push_back(uint32_t(om.to_vertex_handle(he).idx()));
      he = om.next_halfedge_handle(he);
    }
  }
  h.add(uint64_t(om.n_faces()));
  if (!idx.empty()) h.addRaw(idx.data(), idx.size() * 4);
  return h.digest();
}

std::vector<double> gatherAttributes(const Mesh& m) {
  const TriMesh& om = m.om;
  std::vector<double> a(om.n_faces() * kChannels);
  for (auto f : om.faces()) {
    double* d = &a[size_t(f.idx()) * kChannels];
    const Rgb& al = om.property(m.albedo, f);
    const Rgb& sp = om.property(m.specular, f);
    const Sggx& s = om.property(m.sggx, f);
    for (int c = 0; c < 3; ++c) d[c] = al[c], d[3 + c] = sp[c];
    d[6] = om.property(m.coverage, f);
    for (int c = 0; c < 6; ++c) d[7 + c] = s[c];
  }
  return a;
}

void applyOp(const CollapseRecord& rec, const CollapseOp& op, double* attrs) {
  if (op.nG == 0) return;
  double e[kChannels] = {};
  double csum = 0;
  const uint32_t* face = rec.entryFace.data() + op.first;
  const float* wt = rec.entryWeight.data() + op.first;
  for (uint32_t k = 0; k < op.nL; ++k) {
    const double c = wt[k];
    const double* s = attrs + size_t(face[k]) * kChannels;
    csum += c;
    for (int q = 0; q < kChannels; ++q) e[q] += c * s[q];
  }
  const double inv = 1.0 / csum;  // renormalise the float-stored c_k so that they sum to 1
  for (int q = 0; q < kChannels; ++q) e[q] *= inv;
  for (uint32_t g = op.nL; g < op.nL + op.nG; ++g) {
    const double a = wt[g], b = 1.0 - a;
    double* d = attrs + size_t(face[g]) * kChannels;
    for (int q = 0; q < kChannels; ++q) d[q] = a * d[q] + b * e[q];
  }
}

bool prefilterWeights(const double* A, const double* Ap, size_t n, CompactWeights& out) {
  out.lIdx.clear(), out.gIdx.clear(), out.c.clear(), out.a.clear();
  double sa = 0, sap = 0;
  for (size_t i = 0; i < n; ++i) sa += A[i], sap += Ap[i];
  if (!(sa > 0) || !(sap > 0)) return false;
  // eq. 4.4, 4.5: w_i = A_i / sum A, w'_i = A'_i / sum A'. G: w_i < w'_i, L: the others.
  double excess = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = A[i] / sa, wp = Ap[i] / sap;
    if (w < wp) {
      out.gIdx.push_back(uint32_t(i));
      out.a.push_back(w / wp);  // eq. 4.11: w^i_i = w_i / w'_i for i in G
    } else if (w > wp) {
      out.lIdx.push_back(uint32_t(i));
      out.c.push_back(w - wp);
      excess += w - wp;
    }  // w == w': in L with zero excess, keeps its own BRDF and gives nothing
  }
  if (out.gIdx.empty() || !(excess > 0)) {
    out.lIdx.clear(), out.gIdx.clear(), out.c.clear(), out.a.clear();
    return false;
  }
  for (auto& c : out.c) c /= excess;  // c_k = (w_k - w'_k) / sum_{L} (w - w')
  return true;
}

std::vector<double> expandWeights(const CompactWeights& cw, const double* Ap, size_t n) {
  std::vector<double> W(n * n, 0.0);
  for (size_t j = 0; j < n; ++j)
    if (Ap[j] > 0) W[j * n + j] = 1.0;  // L (and unchanged) faces keep their own BRDF
  for (size_t g = 0; g < cw.gIdx.size(); ++g) {
    const size_t j = cw.gIdx[g];
    W[j * n + j] = cw.a[g];
    for (size_t l = 0; l < cw.lIdx.size(); ++l) W[j * n + cw.lIdx[l]] = (1.0 - cw.a[g]) * cw.c[l];
  }
  return W;
}

namespace {

struct Quadric {
  double a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0, b0 = 0, b1 = 0, b2 = 0, c = 0, area = 0;
  void addPlane(const Vec3& n, double d, double w) {
    a00 += w * n[0] * n[0], a01 += w * n[0] * n[1], a02 += w * n[0] * n[2];
    a11 += w * n[1] * n[1], a12 += w * n[1] * n[2], a22 += w * n[2] * n[2];
    b0 += w * d * n[0], b1 += w * d * n[1], b2 += w * d * n[2];
    c += w * d * d, area += w;
  }
  Quadric& operator+=(const Quadric& o) {
    a00 += o.a00, a01 += o.a01, a02 += o.a02, a11 += o.a11, a12 += o.a12, a22 += o.a22;
    b0 += o.b0, b1 += o.b1, b2 += o.b2, c += o.c, area += o.area;
    return *this;
  }
  double eval(const Vec3& v) const {
    const double x = v[0], y = v[1], z = v[2];
    const double q = a00 * x * x + a11 * y * y + a22 * z * z + 2 * (a01 * x * y + a02 * x * z + a12 * y * z) +
                     2 * (b0 * x + b1 * y + b2 * z) + c;
    return std::max(q, 0.0);
  }
};

// Solves the symmetric 3x3 system H x = r by cofactors. Returns false if H is (near) singular.
bool solveSym3(double h00, double h01, double h02, double h11, double h12, double h22, const Vec3& r, Vec3& x) {
  const double c00 = h11 * h22 - h12 * h12, c01 = h02 * h12 - h01 * h22, c02 = h01 * h12 - h02 * h11;
  const double det = h00 * c00 + h01 * c01 + h02 * c02;
  const double scale = std::abs(h00) + std::abs(h11) + std::abs(h22);
  if (!(std::abs(det) > 1e-14 * scale * scale * scale)) return false;
  const double c11 = h00 * h22 - h02 * h02, c12 = h01 * h02 - h00 * h12, c22 = h00 * h11 - h01 * h01;
  const double inv = 1.0 / det;
  x = Vec3((c00 * r[0] + c01 * r[1] + c02 * r[2]) * inv, (c01 * r[0] + c11 * r[1] + c12 * r[2]) * inv,
           (c02 * r[0] + c12 * r[1] + c22 * r[2]) * inv);
  return std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]);
}

struct HeapEntry {
  double cost;
  uint32_t edge, stamp;
};
struct HeapGreater {
  bool operator()(const HeapEntry& a, const HeapEntry& b) const {
    return a.cost > b.cost || (a.cost == b.cost && a.edge > b.edge);
  }
};

class Simplifier {
 public:
  Simplifier(TriMesh& om, const Mesh& in, const Options& opt, Stats& st, Interrupter& intr, CollapseRecord& rec,
             std::vector<double>* attrs)
      : om_(om), in_(in), opt_(opt), st_(st), intr_(intr), rec_(rec), attrs_(attrs) {
    r2_ = opt.resolution * opt.resolution;
    maxErr2_ = opt.maxError > 0 ? opt.maxError * opt.maxError : std::numeric_limits<double>::infinity();
  }

  void run() {
    init();
    size_t iter = 0;
    const size_t initial = heap_.size() + 1;
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end(), HeapGreater());
      HeapEntry top = heap_.back();
      heap_.pop_back();
      if ((++iter & 4095) == 0) intr_.checkpoint(std::min(0.99f, float(st_.collapses) / float(initial)));
      ++st_.heapPops;
      const EH e = om_.edge_handle(int(top.edge));
      if (om_.status(e).deleted() || top.stamp != stamp_[top.edge]) continue;
      inHeap_[top.edge] = 0;
      if (dirty_[top.edge]) {
        dirty_[top.edge] = 0;
        const double c = evalEdge(e);
        if (c != top.cost) {
          if (std::isfinite(c)) push(top.edge, c);
          continue;
        }
      }
      if (!tryCollapse(e, top.cost, false)) rejected_[top.edge] = ownTooLong_ ? 2 : 1;
    }
    if (opt_.verifyTermination) {
      const Stats saved = st_;
      size_t left = 0;
      for (auto e : om_.edges()) {
        if (om_.status(e).deleted()) continue;
        const double c = evalEdge(e);
        if (std::isfinite(c) && tryCollapse(e, c, true)) ++left;
      }
      st_ = saved;
      st_.legalLeft = left;
    }
  }

  std::vector<int32_t> parent;

 private:
  Vec3 P(VH v) const { return om_.point(v); }

  void init() {
    const size_t nv = om_.n_vertices(), ne = om_.n_edges();
    locked_.assign(nv, 0);
    quad_.assign(nv, Quadric());
    parent.assign(nv, -1);
    for (auto f : om_.faces())
      if (!om_.property(in_.macro, f))
        for (auto v : om_.fv_range(f)) locked_[v.idx()] = 1;
    for (auto v : om_.vertices()) {
      if (!locked_[v.idx()]) locked_[v.idx()] = om_.is_boundary(v) || !om_.is_manifold(v) || om_.is_isolated(v);
      (locked_[v.idx()] ? st_.lockedVertices : st_.freeVertices)++;
    }
    // Quadrics from the macro-surface faces only (sub-resolution geometry is not part of the surface).
    for (auto f : om_.faces()) {
      if (!om_.property(in_.macro, f)) continue;
      ++st_.macroFaces;
      auto h = om_.halfedge_handle(f);
      VH a = om_.to_vertex_handle(h), b = om_.to_vertex_handle(om_.next_halfedge_handle(h)),
         c = om_.from_vertex_handle(h);
      if (locked_[a.idx()] && locked_[b.idx()] && locked_[c.idx()]) continue;  // never part of a collapse cost
      Vec3 n = OpenMesh::cross(P(b) - P(a), P(c) - P(a));
      const double len = n.norm();
      if (!(len > 0)) continue;
      n /= len;
      const double d = -OpenMesh::dot(n, P(a)), w = 0.5 * len;
      for (VH v : {a, b, c}) quad_[v.idx()].addPlane(n, d, w);
    }
    stamp_.assign(ne, 0);
    rejected_.assign(ne, 0);
    dirty_.assign(ne, 0);
    inHeap_.assign(ne, 0);
    heapKey_.assign(ne, 0);
    cost_.assign(ne, 0);
    pos_.assign(ne, Vec3(0, 0, 0));
    dir_.assign(ne, 0);
    heap_.reserve(ne);
    for (auto e : om_.edges()) {
      const double c = evalEdge(e);
      if (std::isfinite(c)) {
        heap_.push_back({c, uint32_t(e.idx()), 0});
        inHeap_[e.idx()] = 1, heapKey_[e.idx()] = c;
      }
    }
    std::make_heap(heap_.begin(), heap_.end(), HeapGreater());
  }

  void push(uint32_t e, double c) {
    ++stamp_[e];
    inHeap_[e] = 1, heapKey_[e] = c;
    heap_.push_back({c, e, stamp_[e]});
    std::push_heap(heap_.begin(), heap_.end(), HeapGreater());
  }

  // Computes the placement and cost of collapsing e; stores them. +inf if e cannot be collapsed.
  double evalEdge(EH e) {
    const HH h0 = om_.halfedge_handle(e, 0);
    const VH a = om_.from_vertex_handle(h0), b = om_.to_vertex_handle(h0);
    const bool la = locked_[a.idx()], lb = locked_[b.idx()];
    const uint32_t ei = uint32_t(e.idx());
    if ((la && lb) || (P(a) - P(b)).sqrnorm() > r2_) return cost_[ei] = std::numeric_limits<double>::infinity();
    Quadric q = quad_[a.idx()];
    q += quad_[b.idx()];
    Vec3 p;
    if (la) {
      dir_[ei] = 1, p = P(a);  // collapse b into locked a
    } else if (lb) {
      dir_[ei] = 0, p = P(b);
    } else {
      dir_[ei] = 0;
      p = place(q, a, b, h0);
    }
    pos_[ei] = p;
    return cost_[ei] = q.eval(p);
  }

  // QEM-optimal placement (regularised toward the midpoint m along the quadric's null space), optionally
  // constrained to preserve the enclosed volume (Lindstrom & Turk 1998): g·(v-m) = h.
  Vec3 place(const Quadric& q, VH a, VH b, HH hab) {
    const Vec3 m = 0.5 * (P(a) + P(b));
    const double tr = q.a00 + q.a11 + q.a22;
    if (!(tr > 0)) return m;
    const double eps = 1e-3 * tr / 3.0;
    const double h00 = q.a00 + eps, h11 = q.a11 + eps, h22 = q.a22 + eps;
    // Work relative to m: Q(m + x) = x^T A x + 2 (A m + b)^T x + Q(m).
    const Vec3 am(q.a00 * m[0] + q.a01 * m[1] + q.a02 * m[2], q.a01 * m[0] + q.a11 * m[1] + q.a12 * m[2],
                  q.a02 * m[0] + q.a12 * m[1] + q.a22 * m[2]);
    const Vec3 rhs = -(am + Vec3(q.b0, q.b1, q.b2));
    Vec3 x;
    if (!solveSym3(h00, q.a01, q.a02, h11, q.a12, h22, rhs, x)) return m;
    if (opt_.placement == Placement::Volume) {
      // g = sum over surviving faces (v, u, w) of (u-m) x (w-m); hv = sum over all faces of the old volumes.
      const FH fl = om_.face_handle(hab), fr = om_.face_handle(om_.opposite_halfedge_handle(hab));
      Vec3 g(0, 0, 0);
      double hv = 0, scale = 0;
      auto visit = [&](VH v, bool countShared) {
        for (auto hh : om_.voh_range(v)) {
          const FH f = om_.face_handle(hh);
          if (!f.is_valid()) continue;
          const bool shared = (f == fl || f == fr);
          if (shared && !countShared) continue;
          const Vec3 u = P(om_.to_vertex_handle(hh)) - m, w = P(om_.to_vertex_handle(om_.next_halfedge_handle(hh))) - m;
          const Vec3 uw = OpenMesh::cross(u, w);
          hv += OpenMesh::dot(P(v) - m, uw);
          if (!shared) g += uw, scale += uw.norm();
        }
      };
      visit(a, true);
      visit(b, false);
      const double gg = g.sqrnorm();
      if (gg > 1e-12 * scale * scale && scale > 0) {
        Vec3 y;  // H^-1 g
        if (solveSym3(h00, q.a01, q.a02, h11, q.a12, h22, g, y)) {
          const double gy = OpenMesh::dot(g, y);
          if (gy > 0) {
            const double lambda = (OpenMesh::dot(g, x) - hv) / gy;
            x -= lambda * y;
          }
        }
      }
    }
    return m + x;
  }

  bool tryCollapse(EH e, double cost, bool dryRun) {
    const uint32_t ei = uint32_t(e.idx());
    const HH h = om_.halfedge_handle(e, dir_[ei]);
    const VH from = om_.from_vertex_handle(h), to = om_.to_vertex_handle(h);
    const Vec3 p = pos_[ei];
    ownTooLong_ = false;
    if ((P(from) - P(to)).sqrnorm() > r2_) return ownTooLong_ = true, ++st_.rejectedLength, false;
    if (cost > maxErr2_ * (quad_[from.idx()].area + quad_[to.idx()].area)) return ++st_.rejectedError, false;
    const FH fl = om_.face_handle(h), fr = om_.face_handle(om_.opposite_halfedge_handle(h));
    faces_.clear(), aBefore_.clear(), aAfter_.clear();
    for (FH f : {fl, fr}) {
      if (!f.is_valid()) continue;
      faces_.push_back(uint32_t(f.idx()));
      aBefore_.push_back(faceArea(f));
      aAfter_.push_back(0.0);
    }
    const bool moveTo = !(p == P(to));
    int bad = 0;  // 1: length, 2: flip
    auto visit = [&](VH v, VH other) {
      const Vec3 pv = P(v);
      for (auto hh : om_.voh_range(v)) {
        const VH b = om_.to_vertex_handle(hh);
        if (b != other && (p - P(b)).sqrnorm() > r2_) {
          bad = 1;
          return;
        }
        const FH f = om_.face_handle(hh);
        if (!f.is_valid() || f == fl || f == fr) continue;
        const Vec3 pb = P(b), pc = P(om_.to_vertex_handle(om_.next_halfedge_handle(hh)));
        const Vec3 nOld = OpenMesh::cross(pb - pv, pc - pv), nNew = OpenMesh::cross(pb - p, pc - p);
        const double so = nOld.sqrnorm(), sn = nNew.sqrnorm();
        if (so > 0 && (!(OpenMesh::dot(nOld, nNew) > 0) || !(sn > 1e-24 * so))) {
          bad = 2;
          return;
        }
        faces_.push_back(uint32_t(f.idx()));
        aBefore_.push_back(0.5 * std::sqrt(so));
        aAfter_.push_back(0.5 * std::sqrt(sn));
      }
    };
    visit(from, to);
    if (!bad && moveTo) visit(to, from);
    if (bad == 1) return ++st_.rejectedLength, false;
    if (bad == 2) return ++st_.rejectedFlip, false;
    if (!om_.is_collapse_ok(h)) return ++st_.rejectedLink, false;
    if (dryRun) return true;

    // Pre-filtering weights (eq. 4.11) for this collapse, appended to the record.
    CollapseOp op;
    op.from = uint32_t(from.idx()), op.to = uint32_t(to.idx());
    op.pos[0] = p[0], op.pos[1] = p[1], op.pos[2] = p[2];
    op.first = uint32_t(rec_.entryFace.size());
    if (prefilterWeights(aBefore_.data(), aAfter_.data(), faces_.size(), cw_)) {
      op.nL = uint32_t(cw_.lIdx.size()), op.nG = uint32_t(cw_.gIdx.size());
      for (size_t k = 0; k < cw_.lIdx.size(); ++k) {
        rec_.entryFace.push_back(faces_[cw_.lIdx[k]]);
        rec_.entryWeight.push_back(float(cw_.c[k]));
      }
      for (size_t k = 0; k < cw_.gIdx.size(); ++k) {
        rec_.entryFace.push_back(faces_[cw_.gIdx[k]]);
        rec_.entryWeight.push_back(float(cw_.a[k]));
      }
    }
    rec_.ops.push_back(op);
    if (attrs_) applyOp(rec_, rec_.ops.back(), attrs_->data());

    om_.collapse(h);
    om_.set_point(to, p);
    quad_[to.idx()] += quad_[from.idx()];
    parent[from.idx()] = to.idx();
    ++st_.collapses;

    // Edges around `to`: new quadric and neighbourhood -> re-evaluate. Edges around its neighbours:
    // their legality may have changed (rejected ones go back into the heap) and, for volume placement,
    // their placement too (marked dirty: re-evaluated when popped).
    // Lazy update: if the edge is in the heap with a key <= its new cost (the common case, quadrics
    // only grow), keep that entry and mark the edge dirty: it is re-evaluated when popped.
    for (auto ee : om_.ve_range(to)) {
      const uint32_t k = uint32_t(ee.idx());
      rejected_[k] = 0, dirty_[k] = 0;
      const double c = evalEdge(ee);
      if (!std::isfinite(c)) {
        ++stamp_[k], inHeap_[k] = 0;
      } else if (inHeap_[k] && heapKey_[k] <= c) {
        dirty_[k] = 1;
      } else {
        push(k, c);
      }
    }
    const bool vol = opt_.placement == Placement::Volume;
    for (auto n : om_.vv_range(to)) {
      for (auto ee : om_.ve_range(n)) {
        const uint32_t k = uint32_t(ee.idx());
        const HH hh = om_.halfedge_handle(ee, 0);
        if (om_.from_vertex_handle(hh) == to || om_.to_vertex_handle(hh) == to) continue;
        if (rejected_[k] == 1) {  // 2 = the edge itself is too long: only moving an endpoint can change that
          rejected_[k] = 0;
          dirty_[k] = vol;
          if (std::isfinite(cost_[k]) && !inHeap_[k]) push(k, cost_[k]);
        } else if (vol) {
          dirty_[k] = 1;
        }
      }
    }
    return true;
  }

  double faceArea(FH f) const {
    auto hh = om_.halfedge_handle(f);
    const Vec3 a = P(om_.to_vertex_handle(hh)), b = P(om_.to_vertex_handle(om_.next_halfedge_handle(hh))),
               c = P(om_.from_vertex_handle(hh));
    return 0.5 * OpenMesh::cross(b - a, c - a).norm();
  }

  TriMesh& om_;
  const Mesh& in_;
  const Options& opt_;
  Stats& st_;
  Interrupter& intr_;
  CollapseRecord& rec_;
  std::vector<double>* attrs_;
  double r2_ = 0, maxErr2_ = 0;
  bool ownTooLong_ = false;
  std::vector<uint8_t> locked_, rejected_, dirty_, dir_, inHeap_;
  std::vector<double> heapKey_;
  std::vector<Quadric> quad_;
  std::vector<uint32_t> stamp_;
  std::vector<double> cost_;
  std::vector<Vec3> pos_;
  std::vector<HeapEntry> heap_;
  std::vector<uint32_t> faces_;
  std::vector<double> aBefore_, aAfter_;
  CompactWeights cw_;
};

}  // namespace

std::shared_ptr<CollapseRecord> simplifyMacroSurfaces(const Mesh& in, const Options& opt, Interrupter& intr, Stats* stats,
                                                      std::vector<double>* inlineAttrs) {
  if (!(opt.resolution > 0) || !std::isfinite(opt.resolution))
    throw ParamError("resolution", "must be a finite number > 0 (world units)");
  const TriMesh& iom = in.om;
  if (iom.n_vertices() > uint64_t(INT32_MAX) || iom.n_faces() > uint64_t(INT32_MAX) / 3)
    throw InputError("Simplify: mesh too large (" + std::to_string(iom.n_faces()) + " faces)", in.sourceName);
  for (auto v : iom.vertices())
    if (iom.status(v).deleted()) throw InputError("Simplify: input mesh has deleted elements (not garbage collected)", in.sourceName);
  if (inlineAttrs && inlineAttrs->size() != iom.n_faces() * kChannels)
    throw ComputeError("simplifyMacroSurfaces: inline attribute array has the wrong size");
  for (auto v : iom.vertices()) {
    const Vec3& p = iom.point(v);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw InputError("Simplify: vertex " + std::to_string(v.idx()) + " has a non-finite position", in.sourceName);
  }

  Stats localStats;
  Stats& st = stats ? *stats : localStats;
  st = Stats();
  st.inputFaces = iom.n_faces();

  auto rec = std::make_shared<CollapseRecord>();
  rec->inVertices = uint32_t(iom.n_vertices());
  rec->inFaces = uint32_t(iom.n_faces());
  rec->inGeometry = geometryHash(in);
  rec->resolution = opt.resolution;

  auto geo = std::make_shared<Mesh>(in);
  TriMesh& om = geo->om;
  OpenMesh::VPropHandleT<int32_t> origV;
  OpenMesh::FPropHandleT<int32_t> origF;
  om.add_property(origV);
  om.add_property(origF);
  for (auto v : om.vertices()) om.property(origV, v) = v.idx();
  for (auto f : om.faces()) om.property(origF, f) = f.idx();

  std::vector<int32_t> parent;
  {
    Simplifier s(om, in, opt, st, intr, *rec, inlineAttrs);
    s.run();
    parent = std::move(s.parent);
  }
  intr.checkpoint(0.99f);
  om.garbage_collection();

  // Maps input -> output.
  std::vector<int32_t> newV(iom.n_vertices(), -1);
  for (auto v : om.vertices()) newV[om.property(origV, v)] = v.idx();
  rec->vertexMap.assign(iom.n_vertices(), -1);
  for (size_t v = 0; v < parent.size(); ++v) {
    int32_t r = int32_t(v);
    while (parent[r] >= 0) r = parent[r];
    rec->vertexMap[v] = newV[r];
    if (newV[r] < 0) throw ComputeError("Simplify: internal error, vertex " + std::to_string(v) + " lost");
  }
  rec->faceMap.assign(iom.n_faces(), -1);
  rec->outFaceSource.resize(om.n_faces());
  rec->outCornerSource.resize(om.n_faces() * 3);
  for (auto f : om.faces()) {
    const int32_t F = om.property(origF, f);
    rec->faceMap[F] = f.idx();
    rec->outFaceSource[f.idx()] = uint32_t(F);
    // Output corner k (from halfedge_handle(f)) <- input corner with the same (mapped) vertex.
    int32_t inV[3];
    auto ih = iom.halfedge_handle(iom.face_handle(F));
    for (int k = 0; k < 3; ++k) inV[k] = rec->vertexMap[iom.to_vertex_handle(ih).idx()], ih = iom.next_halfedge_handle(ih);
    auto oh = om.halfedge_handle(f);
    const int32_t v0 = om.to_vertex_handle(oh).idx();
    int s = 0;
    while (s < 3 && inV[s] != v0) ++s;
    if (s == 3) throw ComputeError("Simplify: internal error, output face " + std::to_string(f.idx()) + " lost its corners");
    for (int k = 0; k < 3; ++k) {
      if (inV[(s + k) % 3] != om.to_vertex_handle(oh).idx())
        throw ComputeError("Simplify: internal error, output face " + std::to_string(f.idx()) + " corner order");
      rec->outCornerSource[3 * size_t(f.idx()) + k] = uint32_t(3 * F + (s + k) % 3);
      oh = om.next_halfedge_handle(oh);
    }
  }
  om.remove_property(origV);
  om.remove_property(origF);
  // The record holds geometry only: default reflectance, no materials (replay takes them from its input).
  for (auto f : om.faces()) {
    const uint8_t mac = om.property(geo->macro, f);
    const int32_t src = om.property(geo->source, f);
    geo->setDefaultAttributes(f);
    om.property(geo->macro, f) = mac;
    om.property(geo->source, f) = src;
  }
  geo->materials.clear();
  geo->colorSpace.clear();
  geo->sourceName.clear();
  st.outputFaces = om.n_faces();
  st.outputVertices = om.n_vertices();
  rec->geometry = std::move(geo);
  return rec;
}

std::shared_ptr<Mesh> replayPrefilter(const CollapseRecord& rec, const Mesh& attributed, Interrupter& intr) {
  const TriMesh& iom = attributed.om;
  if (iom.n_vertices() != rec.inVertices || iom.n_faces() != rec.inFaces)
    throw InputError("PrefilterReplay: input mesh has " + std::to_string(iom.n_vertices()) + " vertices / " +
                         std::to_string(iom.n_faces()) + " faces, the record expects " + std::to_string(rec.inVertices) +
                         " / " + std::to_string(rec.inFaces) + " (not the mesh that was simplified)",
                     attributed.sourceName);
  if (!(geometryHash(attributed) == rec.inGeometry))
    throw InputError("PrefilterReplay: input mesh geometry (positions/faces) differs from the simplified mesh's",
                     attributed.sourceName);
  if (!rec.geometry) throw InputError("PrefilterReplay: record has no geometry");
  std::vector<double> attrs = gatherAttributes(attributed);
  for (size_t i = 0; i < rec.ops.size(); ++i) {
    if ((i & 16383) == 16383) intr.checkpoint(float(i) / float(rec.ops.size()));
    applyOp(rec, rec.ops[i], attrs.data());
  }
  auto out = std::make_shared<Mesh>(*rec.geometry);
  out->materials = attributed.materials;
  out->colorSpace = attributed.colorSpace;
  out->sourceName = attributed.sourceName;
  TriMesh& om = out->om;
  for (auto f : om.faces()) {
    const uint32_t F = rec.outFaceSource[f.idx()];
    const double* d = &attrs[size_t(F) * kChannels];
    Rgb& al = om.property(out->albedo, f);
    Rgb& sp = om.property(out->specular, f);
    Sggx& s = om.property(out->sggx, f);
    for (int c = 0; c < 3; ++c) al[c] = float(d[c]), sp[c] = float(d[3 + c]);
    om.property(out->coverage, f) = float(d[6]);
    for (int c = 0; c < 6; ++c) s[c] = float(d[7 + c]);
    om.property(out->material, f) = iom.property(attributed.material, iom.face_handle(int(F)));
    auto oh = om.halfedge_handle(f);
    for (int k = 0; k < 3; ++k) {
      const uint32_t src = rec.outCornerSource[3 * size_t(f.idx()) + k];
      auto ih = iom.halfedge_handle(iom.face_handle(int(src / 3)));
      for (uint32_t j = 0; j < src % 3; ++j) ih = iom.next_halfedge_handle(ih);
      om.set_texcoord2D(oh, iom.texcoord2D(ih));
      oh = om.next_halfedge_handle(oh);
    }
  }
  return out;
}

}  // namespace simplify
}  // namespace lodgraph
