// Macro-surface edge-collapse simplification + BRDF pre-filtering replay.
// Paper: Loubet & Neyret 2017, Sec. 4.1 (edge collapses, resolution-based, QEM priority, placement),
// Sec. 4.3 (eq. 4.4-4.12: pre-filtering weights and linear filtering), Appendix B (proof of eq. 4.10).
// See simplify.hpp for the policies (locking, legality, determinism).
#include "edge_collapse.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "lodgraph/data/connectivity.hpp"
#include "lodgraph/error.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph {

namespace {
constexpr uint32_t kRecordFormat = 3;  // 3: no outCornerSource (always corner k of outFaceSource); 2: inUv
// Plain 3-vector of the collapse loop. OpenMesh's VectorT (std::array + std::transform/accumulate) left
// stack round trips in the hot loops at -O2 (perf: ~25% of the loop); these operators evaluate the very
// same expressions in the same order (a+b componentwise, dot = (x*x' + y*y') + z*z', cross as OpenMesh's
// operator%), so the results are bit-identical.
struct Vec3 {
  double v[3];
  Vec3() = default;
  constexpr Vec3(double x, double y, double z) : v{x, y, z} {}
  Vec3(const OpenMesh::Vec3d& o) : v{o[0], o[1], o[2]} {}  // NOLINT: implicit at the OpenMesh boundary
  operator OpenMesh::Vec3d() const { return OpenMesh::Vec3d(v[0], v[1], v[2]); }
  double& operator[](int i) { return v[i]; }
  double operator[](int i) const { return v[i]; }
  Vec3& operator+=(const Vec3& o) { v[0] += o.v[0], v[1] += o.v[1], v[2] += o.v[2]; return *this; }
  Vec3& operator-=(const Vec3& o) { v[0] -= o.v[0], v[1] -= o.v[1], v[2] -= o.v[2]; return *this; }
  Vec3& operator*=(double s) { v[0] *= s, v[1] *= s, v[2] *= s; return *this; }
  Vec3& operator/=(double s) { v[0] /= s, v[1] /= s, v[2] /= s; return *this; }
  Vec3 operator+(const Vec3& o) const { return {v[0] + o.v[0], v[1] + o.v[1], v[2] + o.v[2]}; }
  Vec3 operator-(const Vec3& o) const { return {v[0] - o.v[0], v[1] - o.v[1], v[2] - o.v[2]}; }
  Vec3 operator-() const { return {-v[0], -v[1], -v[2]}; }
  Vec3 operator*(double s) const { return {v[0] * s, v[1] * s, v[2] * s}; }
  bool operator==(const Vec3& o) const { return v[0] == o.v[0] && v[1] == o.v[1] && v[2] == o.v[2]; }
  double sqrnorm() const { return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]; }
  double norm() const { return std::sqrt(sqrnorm()); }
};
inline Vec3 operator*(double s, const Vec3& a) { return a * s; }
inline double dot(const Vec3& a, const Vec3& b) { return a.v[0] * b.v[0] + a.v[1] * b.v[1] + a.v[2] * b.v[2]; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.v[1] * b.v[2] - a.v[2] * b.v[1], a.v[2] * b.v[0] - a.v[0] * b.v[2], a.v[0] * b.v[1] - a.v[1] * b.v[0]};
}
using VH = TriMesh::VertexHandle;
using FH = TriMesh::FaceHandle;
using HH = TriMesh::HalfedgeHandle;
using EH = TriMesh::EdgeHandle;
}  // namespace

size_t CollapseRecord::memoryBytes() const {
  return sizeof(*this) + ops.size() * sizeof(CollapseOp) + entryFace.size() * 4 + entryWeight.size() * 4 +
         (vertexMap.size() + faceMap.size() + outFaceSource.size()) * 4 +
         (geometry ? geometry->memoryBytes() : 0) + (plan ? plan->memoryBytes() : 0);
}

size_t ReplayPlan::memoryBytes() const {
  return sizeof(*this) + (rowFace.size() + entryRow.size()) * 4 + segments.size() * sizeof(Segment);
}

std::shared_ptr<const ReplayPlan> buildReplayPlan(const CollapseRecord& rec) { return buildReplayPlan(rec, {}); }

std::shared_ptr<const ReplayPlan> buildReplayPlan(const CollapseRecord& rec, const std::vector<PlanRun>& runs) {
  auto plan = std::make_shared<ReplayPlan>();
  constexpr uint32_t kNoRow = 0xffffffffu;
  std::vector<uint32_t> row(rec.entryFace.empty() ? 0 : rec.inFaces, kNoRow);  // input face -> row
  plan->entryRow.resize(rec.entryFace.size());
  for (size_t i = 0; i < rec.entryFace.size(); ++i) {
    const uint32_t F = rec.entryFace[i];
    if (row[F] == kNoRow) row[F] = uint32_t(plan->rowFace.size()), plan->rowFace.push_back(F);
    plan->entryRow[i] = row[F];
  }
  const size_t nfo = rec.outFaceSource.size();
  bool identity = rec.ops.empty() && nfo == rec.inFaces;
  auto& seg = plan->segments;
  auto append = [&](uint32_t F, uint32_t len) {  // len faces from F on, none with a row
    if (!seg.empty() && seg.back().len > 0 && seg.back().in + seg.back().len == F) seg.back().len += len;
    else seg.push_back({F, len, 0});
  };
  auto run = runs.begin();
  for (size_t f = 0; f < nfo; ++f) {
    if (run != runs.end() && run->out == f && run->len > 0) {  // as the faces one by one below (checked by the tests)
      identity = identity && run->first == f;
      append(run->first, run->len);
      f += run->len - 1, ++run;
      continue;
    }
    const uint32_t F = rec.outFaceSource[f];
    identity = identity && F == f;
    if (!row.empty() && row[F] != kNoRow) {
      seg.push_back({F, 0, row[F]});
    } else {
      append(F, 1);
    }
  }
  plan->identity = identity;
  return plan;
}

void serializeCollapseRecord(const CollapseRecord& r, ByteWriter& w) {
  w.u32(kRecordFormat);
  w.u32(r.inVertices);
  w.u32(r.inFaces);
  w.pod(r.inGeometry);
  w.pod(r.inUv);
  w.f64(r.resolution);
  w.vec(r.ops);
  w.vec(r.entryFace);
  w.vec(r.entryWeight);
  w.vec(r.vertexMap);
  w.vec(r.faceMap);
  w.vec(r.outFaceSource);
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
  r->inUv = rd.pod<Hash128>();
  r->resolution = rd.f64();
  r->ops = rd.vec<CollapseOp>();
  r->entryFace = rd.vec<uint32_t>();
  r->entryWeight = rd.vec<float>();
  r->vertexMap = rd.vec<int32_t>();
  r->faceMap = rd.vec<int32_t>();
  r->outFaceSource = rd.vec<uint32_t>();
  r->geometry = deserializeMesh(rd);
  const size_t nvo = r->geometry->om().n_vertices(), nfo = r->geometry->om().n_faces();
  if (r->entryFace.size() != r->entryWeight.size()) throw bad("entry arrays differ in size");
  if (r->vertexMap.size() != r->inVertices || r->faceMap.size() != r->inFaces) throw bad("map sizes");
  if (r->outFaceSource.size() != nfo) throw bad("output face arrays");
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
  r->plan = buildReplayPlan(*r);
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

namespace {
// The kChannels filtered attributes of face F (albedo RGB, specular RGB, coverage, SGGX) into d.
inline void loadChannels(const Mesh& m, size_t F, double* d) {
  const Rgb& al = m.albedo.data()[F];
  const Rgb& sp = m.specular.data()[F];
  const Sggx& sg = m.sggx.data()[F];
  for (int c = 0; c < 3; ++c) d[c] = al[c], d[3 + c] = sp[c];
  d[6] = m.coverage.data()[F];
  for (int c = 0; c < 6; ++c) d[7 + c] = sg[c];
}
}  // namespace

std::vector<double> gatherAttributes(const Mesh& m) {
  const size_t nf = m.om().n_faces();
  std::vector<double> a(nf * kChannels);
  for (size_t f = 0; f < nf; ++f) loadChannels(m, f, &a[f * kChannels]);
  return a;
}

// eq. 4.12 for one collapse: e = Σ_L c_k x_k (the c_k renormalised to sum 1), then x_g ← a_g x_g + (1 − a_g) e
// for g in G. rows[entry] is the entry's attribute row (its face id itself, or a replay row).
void applyOpRows(const CollapseRecord& rec, const CollapseOp& op, const uint32_t* rows, double* attrs) {
  if (op.nG == 0) return;
  const uint32_t* row = rows + op.first;
  const float* wt = rec.entryWeight.data() + op.first;
#if defined(__SSE2__)
  // Channels 0..11 two at a time, channel 12 alone: the same IEEE multiplies and adds, element by element, as
  // the scalar expressions below (SSE2 has no FMA to contract them into), so the same bits.
  static_assert(kChannels == 13, "six pairs and one");
  __m128d e[6];
  for (auto& v : e) v = _mm_setzero_pd();
  double e12 = 0, csum = 0;
  for (uint32_t k = 0; k < op.nL; ++k) {
    const double c = wt[k];
    const double* s = attrs + size_t(row[k]) * kChannels;
    csum += c;
    const __m128d cv = _mm_set1_pd(c);
    for (int j = 0; j < 6; ++j) e[j] = _mm_add_pd(e[j], _mm_mul_pd(cv, _mm_loadu_pd(s + 2 * j)));
    e12 += c * s[12];
  }
  const double inv = 1.0 / csum;  // renormalise the float-stored c_k so that they sum to 1
  const __m128d iv = _mm_set1_pd(inv);
  for (auto& v : e) v = _mm_mul_pd(v, iv);
  e12 *= inv;
  for (uint32_t g = op.nL; g < op.nL + op.nG; ++g) {
    const double a = wt[g], b = 1.0 - a;
    double* d = attrs + size_t(row[g]) * kChannels;
    const __m128d av = _mm_set1_pd(a), bv = _mm_set1_pd(b);
    for (int j = 0; j < 6; ++j)
      _mm_storeu_pd(d + 2 * j, _mm_add_pd(_mm_mul_pd(av, _mm_loadu_pd(d + 2 * j)), _mm_mul_pd(bv, e[j])));
    d[12] = a * d[12] + b * e12;
  }
#else
  double e[kChannels] = {};
  double csum = 0;
  for (uint32_t k = 0; k < op.nL; ++k) {
    const double c = wt[k];
    const double* s = attrs + size_t(row[k]) * kChannels;
    csum += c;
    for (int q = 0; q < kChannels; ++q) e[q] += c * s[q];
  }
  const double inv = 1.0 / csum;  // renormalise the float-stored c_k so that they sum to 1
  for (int q = 0; q < kChannels; ++q) e[q] *= inv;
  for (uint32_t g = op.nL; g < op.nL + op.nG; ++g) {
    const double a = wt[g], b = 1.0 - a;
    double* d = attrs + size_t(row[g]) * kChannels;
    for (int q = 0; q < kChannels; ++q) d[q] = a * d[q] + b * e[q];
  }
#endif
}

void applyOp(const CollapseRecord& rec, const CollapseOp& op, double* attrs) {
  applyOpRows(rec, op, rec.entryFace.data(), attrs);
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

// Symmetric 3x3 system H x = r solved by cofactors; the cofactors are computed once per H (placement solves
// two right-hand sides with the same H). ok == false if H is (near) singular.
struct Sym3Solver {
  double c00, c01, c02, c11 = 0, c12 = 0, c22 = 0, inv = 0;
  bool ok;
  Sym3Solver(double h00, double h01, double h02, double h11, double h12, double h22) {
    c00 = h11 * h22 - h12 * h12, c01 = h02 * h12 - h01 * h22, c02 = h01 * h12 - h02 * h11;
    const double det = h00 * c00 + h01 * c01 + h02 * c02;
    const double scale = std::abs(h00) + std::abs(h11) + std::abs(h22);
    ok = std::abs(det) > 1e-14 * scale * scale * scale;
    if (!ok) return;
    c11 = h00 * h22 - h02 * h02, c12 = h01 * h02 - h00 * h12, c22 = h00 * h11 - h01 * h01;
    inv = 1.0 / det;
  }
  // false if singular or the solution is not finite.
  bool solve(const Vec3& r, Vec3& x) const {
    if (!ok) return false;
    x = Vec3((c00 * r[0] + c01 * r[1] + c02 * r[2]) * inv, (c01 * r[0] + c11 * r[1] + c12 * r[2]) * inv,
             (c02 * r[0] + c12 * r[1] + c22 * r[2]) * inv);
    return std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]);
  }
};

// Indexed 8-ary min-heap of edge ids keyed by (cost, edge id): keys are updated in place (no stale
// entries); ties are broken by the edge id, so the order is a strict total order (deterministic, and
// independent of the heap's arity or layout). An item is one 64-bit integer: the cost rounded to single
// precision (its IEEE bits: monotone for non-negative floats; -0 is stored as +0, equal to it) above the edge
// id, so costs within a float's rounding (7 digits) order by edge id, compared as plain integers. 8-ary: the 8
// children of a node share one cache line, a third of the levels of a binary heap; the items of a 4,000-edge
// heap (oak_medium's) fit in L1 (its loop: 1.10 -> 1.04 ms against 16-byte double-keyed items, 4-ary).
// The cost itself (exact) is the caller's (EdgeState::cost): only the order uses the rounded key.
class EdgeHeap {
 public:
  // linear: the reference queue of Options::linearQueue (items unordered, the minimum found by a scan).
  void init(size_t n, bool linear = false) { pos_.assign(n, kAbsent), h_.clear(), h_.reserve(n), linear_ = linear; }
  bool empty() const { return h_.empty(); }
  size_t size() const { return h_.size(); }
  uint32_t top() const {
    if (!linear_) return uint32_t(h_[0]);
    Item m = h_[0];
    for (size_t i = 1; i < h_.size(); ++i) m = h_[i] < m ? h_[i] : m;
    return uint32_t(m);
  }
  // Whether e (in the heap) is queued at the key cost k rounds to.
  bool hasKey(uint32_t e, double k) const { return h_[pos_[e]] == item(k, e); }
  void prefetch(uint32_t e) const { __builtin_prefetch(&pos_[e]); }
  // The item of e (after prefetch(e) had time to land): set(e) then does not wait on it.
  void prefetchItem(uint32_t e) const {
    if (pos_[e] != kAbsent) __builtin_prefetch(&h_[pos_[e]]);
  }
  // Bulk load (then call heapify once).
  void append(uint32_t e, double k) { pos_[e] = uint32_t(h_.size()), h_.push_back(item(k, e)); }
  void heapify() {
    if (linear_) return;
    for (size_t i = h_.size() / kArity + 1; i-- > 0;)
      if (i < h_.size()) down(uint32_t(i));
  }
  void set(uint32_t e, double k) {
    if (pos_[e] == kAbsent) {
      append(e, k);
      if (!linear_) up(pos_[e]);
      return;
    }
    const uint32_t i = pos_[e];
    const Item old = h_[i], now = item(k, e);
    h_[i] = now;
    if (linear_) return;
    if (now < old) up(i);
    else if (old < now) down(i);
  }
  void remove(uint32_t e) {
    const uint32_t i = pos_[e];
    if (i == kAbsent) return;
    pos_[e] = kAbsent;
    const Item last = h_.back();
    h_.pop_back();
    if (i == h_.size()) return;
    h_[i] = last, pos_[uint32_t(last)] = i;
    if (linear_) return;
    if (i > 0 && last < h_[(i - 1) / kArity]) return up(i);
    downToLeaf(i);
  }

 private:
  using Item = uint64_t;  // float cost bits << 32 | edge id
  static constexpr uint32_t kAbsent = 0xffffffffu, kArity = 8;
  static Item item(double k, uint32_t e) {
    const float f = float(k) + 0.f;  // -0 -> +0; beyond FLT_MAX: inf, still above every finite key
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    return Item(bits) << 32 | e;
  }
  static Item min(Item a, Item b) { return b < a ? b : a; }  // by value: a select, not a chain of loads
  // The least of 8 items as a tournament, depth 3 (the empty asm statements keep the compiler from re-associating
  // it into a chain of 7 dependent selects, which it did: twice the latency of a sift step).
  static Item min8(const Item* c) {
    Item m01 = min(c[0], c[1]), m23 = min(c[2], c[3]), m45 = min(c[4], c[5]), m67 = min(c[6], c[7]);
    asm("" : "+r"(m01), "+r"(m23), "+r"(m45), "+r"(m67));
    Item m03 = min(m01, m23), m47 = min(m45, m67);
    asm("" : "+r"(m03), "+r"(m47));
    return min(m03, m47);
  }
  // The least child of node i (its children c0 = 8i + 1 .. n - 1 at most 8: one line).
  Item minChild(uint32_t i, uint32_t c0, uint32_t n) const {
    const Item* ch = h_.children(i);
    if (c0 + kArity <= n) return min8(ch);  // all eight (the common case): the branch-free tournament
    Item m = ch[0];
    for (uint32_t j = 1; c0 + j < n; ++j) m = min(m, ch[j]);
    return m;
  }
  void up(uint32_t i) {
    const Item x = h_[i];
    while (i > 0) {
      const uint32_t p = (i - 1) / kArity;
      const Item hp = h_[p];
      if (!(x < hp)) break;
      h_[i] = hp, pos_[uint32_t(hp)] = i, i = p;
    }
    h_[i] = x, pos_[uint32_t(x)] = i;
  }
  void down(uint32_t i) {
    const Item x = h_[i];
    const uint32_t n = uint32_t(h_.size());
    for (;;) {
      const uint32_t c0 = kArity * i + 1;
      if (c0 >= n) break;
      const Item m = minChild(i, c0, n);
      if (!(m < x)) break;
      const uint32_t c = pos_[uint32_t(m)];  // the item names its edge, whose slot is its position
      h_[i] = m, pos_[uint32_t(m)] = i, i = c;
    }
    h_[i] = x, pos_[uint32_t(x)] = i;
  }
  // down(i) for an item that most likely belongs near the leaves (the last one, moved into a hole): the hole goes
  // down to a leaf along the smaller children without comparing them to x (no data-dependent exit), then x goes
  // up from there (Floyd's bottom-up sift, usually no step).
  void downToLeaf(uint32_t i) {
    const Item x = h_[i];
    const uint32_t n = uint32_t(h_.size()), top = i;
    for (;;) {
      const uint32_t c0 = kArity * i + 1;
      if (c0 >= n) break;
      const Item m = minChild(i, c0, n);
      const uint32_t c = pos_[uint32_t(m)];
      h_[i] = m, pos_[uint32_t(m)] = i, i = c;
    }
    while (i > top) {
      const uint32_t p = (i - 1) / kArity;
      const Item hp = h_[p];
      if (!(x < hp)) break;
      h_[i] = hp, pos_[uint32_t(hp)] = i, i = p;
    }
    h_[i] = x, pos_[uint32_t(x)] = i;
  }
  // Items at offset 7 of a 64-byte line: the children 8i+1..8i+8 of any node i then fill line i + 1.
  struct alignas(64) Line {
    Item it[kArity];
  };
  class Storage {
   public:
    void clear() { n_ = 0; }
    void reserve(size_t n) { lines_.reserve((n + kArity - 1) / kArity + 1); }
    size_t size() const { return n_; }
    bool empty() const { return n_ == 0; }
    Item& operator[](size_t i) { return lines_[(i + kArity - 1) / kArity].it[(i + kArity - 1) % kArity]; }
    const Item& operator[](size_t i) const { return lines_[(i + kArity - 1) / kArity].it[(i + kArity - 1) % kArity]; }
    const Item* children(size_t i) const { return lines_[i + 1].it; }
    Item& back() { return (*this)[n_ - 1]; }
    void push_back(const Item& x) {
      if ((n_ + kArity - 1) / kArity >= lines_.size()) lines_.emplace_back();
      (*this)[n_++] = x;
    }
    void pop_back() { --n_; }

   private:
    std::vector<Line> lines_;
    size_t n_ = 0;
  };
  Storage h_;
  std::vector<uint32_t> pos_;
  bool linear_ = false;
};

// Volume sum of a free vertex v: X_v = sum over its faces f = (v, u, w) (counter-clockwise from v) of
// (u-v)x(w-v), twice its fan's vector area. A free vertex's fan is closed (no boundary, manifold), so for any
// point m, sum (u-m)x(w-m) = X_v as well (the terms m x (u-w) telescope to zero around the fan), and
// sum det(v-m, u-m, w-m) = (v-m).X_v: X_v alone gives the Lindstrom-Turk volume constraint of an edge in O(1)
// (see place()), in coordinates relative to the edge (no large-coordinate cancellation). Each term is the face's
// doubled vector area, the same from any of its corners: X_v is the sum of the per-face vectors N_ over v's faces
// (kept for the faces a collapse moves, from the flip test's new normals), no walk of the fan's positions.

// Compact indexed triangle structure of the collapse loop (replaces OpenMesh's circulators and collapse machinery,
// which dominated the profile). Halfedge he = 4f+k (k < 3; slot 3 unused: the face and the next/previous
// corner are a shift and a mask, not a division by 3, which was a tenth of the loop's profile) of face f points to
// corner k (fv[he]) and comes from corner k+2
// (the corner order of the input's halfedge_handle(f), so output corners keep the input's order); opp[he] is the
// opposite halfedge or kNone (mesh boundary). It holds the active region only (free vertices, their neighbours, the
// faces touching them), with local face ids in input order, vertex ids in order of first use by those faces. Edge ids
// are numbered by the edge's first corner in face order (face index, then corner k of the face's corner order), and
// that corner's halfedge represents the edge: the tie break and the collapse direction then depend only on the face
// list, not on how the input kernel numbered its edges (a mesh read from a file and the same mesh loaded from the
// cache, whose edge numbering differs, give the same bytes). A collapse merges two pairs of edges and the edge
// incident to `to` keeps its id. Vertex -> corner lists (its corners 4f + k in its faces, a pool with per-vertex
// capacity) make one-rings of non-manifold (locked) vertices enumerable too; a corner id is the halfedge entering
// the vertex in that face, so a walk of the one-ring reads no face's corners to find the vertex among them.
constexpr uint32_t kNone = 0xffffffffu;
inline uint32_t nxt(uint32_t h) { return (h & 3) == 2 ? h - 2 : h + 1; }
inline uint32_t prv(uint32_t h) { return (h & 3) == 0 ? h + 2 : h - 1; }
inline uint32_t faceOf(uint32_t h) { return h >> 2; }
inline uint32_t cornerOf(size_t f, uint32_t k) { return uint32_t(4 * f + k); }

class VertexCorners {  // per vertex: its corners 4f + k (see above)
 public:
  void init(const std::vector<uint32_t>& count) {
    const size_t n = count.size();
    slot_.resize(n);
    size_t total = 0;
    for (size_t v = 0; v < n; ++v) slot_[v] = {uint32_t(total), 0, count[v] + 4, 0}, total += slot_[v].cap;
    if (total > UINT32_MAX) throw ComputeError("Simplify: mesh too large for the vertex-face lists");
    pool_.resize(total);
  }
  uint32_t size(uint32_t v) const { return slot_[v].cnt; }
  void prefetch(uint32_t v) const { __builtin_prefetch(&slot_[v]); }
  void prefetchList(uint32_t v) const { __builtin_prefetch(pool_.data() + slot_[v].off); }
  const uint32_t* data(uint32_t v) const { return pool_.data() + slot_[v].off; }
  void add(uint32_t v, uint32_t corner) {
    Slot& s = slot_[v];
    if (s.cnt == s.cap) {  // relocate to the end of the pool with twice the capacity
      const size_t o = pool_.size();
      if (o + 2 * size_t(s.cap) > UINT32_MAX) throw ComputeError("Simplify: vertex-face pool overflow");
      pool_.resize(o + 2 * size_t(s.cap));
      std::copy_n(pool_.begin() + s.off, s.cnt, pool_.begin() + o);
      s.off = uint32_t(o), s.cap *= 2;
    }
    pool_[s.off + s.cnt++] = corner;
  }
  void removeFace(uint32_t v, uint32_t f) {  // v's corner in face f (order-preserving)
    Slot& s = slot_[v];
    uint32_t* d = pool_.data() + s.off;
    const uint32_t n = s.cnt;
    for (uint32_t i = 0; i < n; ++i)
      if (faceOf(d[i]) == f) {
        std::copy(d + i + 1, d + n, d + i);
        --s.cnt;
        return;
      }
  }
  void clear(uint32_t v) { slot_[v].cnt = 0; }

 private:
  // Offset, count and capacity of a vertex's list side by side: one cache line per vertex lookup (three
  // separate arrays were three misses on a random vertex).
  struct Slot {
    uint32_t off, cnt, cap, pad;
  };
  std::vector<Slot> slot_;
  std::vector<uint32_t> pool_;
};

class Simplifier {
 public:
  Simplifier(const Mesh& in, const Options& opt, Stats& st, Interrupter& intr, CollapseRecord& rec,
             std::vector<double>* attrs)
      : in_(in), iom_(in.om()), opt_(opt), st_(st), intr_(intr), rec_(rec), attrs_(attrs) {
    r2_ = opt.resolution * opt.resolution;
    maxErr2_ = opt.maxError > 0 ? opt.maxError * opt.maxError : std::numeric_limits<double>::infinity();
  }

  // flatten: inline every helper of the loop (evaluation, heap, one-ring walks) into it.
  [[gnu::flatten]] void run() {
    const auto t0 = std::chrono::steady_clock::now();
    init();
    const auto t1 = std::chrono::steady_clock::now();
    st_.setupSeconds = std::chrono::duration<double>(t1 - t0).count();
    size_t iter = 0;
    const size_t initial = heap_.size() + 1;
    while (!heap_.empty()) {
      if ((++iter & 4095) == 0) intr_.checkpoint(std::min(0.99f, float(st_.collapses) / float(initial)));
      ++st_.heapPops;
      const uint32_t e = heap_.top();
      if (ef_[e] & kDirty) {  // placement may have changed since the key was computed: re-evaluate in place
        ef_[e] &= uint8_t(~kDirty);
        const double c = evalEdge(e);
        if (!std::isfinite(c)) {
          heap_.remove(e);
          continue;
        }
        if (!heap_.hasKey(e, c)) {
          heap_.set(e, c);
          if (heap_.top() != e) continue;
          ++st_.heapPops;  // still the minimum: taken now, as the next pop would (the same count)
        }
      }
      const double cost = es_[e].cost;  // the exact cost its key rounds (evalEdge keeps them in step)
      heap_.remove(e);
      // The next top (usually still the top after this collapse): its data is requested in three steps while
      // this collapse runs (edge here, its halfedge's face in tryCollapse, then its endpoints' data), each step's
      // addresses read from the previous step's lines.
      next_ = heap_.empty() ? kNone : heap_.top();
      if (next_ != kNone) __builtin_prefetch(&heOf_[next_]), __builtin_prefetch(&ef_[next_]), __builtin_prefetch(&es_[next_]);
      if (!tryCollapse(e, cost, false)) ef_[e] = uint8_t((ef_[e] & ~kRejMask) | (ownTooLong_ ? kRejOwn : kRej));
    }
    st_.loopSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    if (opt_.verifyTermination) {
      const Stats saved = st_;
      size_t left = 0;
      for (uint32_t e = 0; e < heOf_.size(); ++e) {
        if (heOf_[e] == kNone) continue;
        const double c = evalEdge(e);
        if (std::isfinite(c) && tryCollapse(e, c, true)) ++left;
      }
      st_ = saved;
      st_.legalLeft = left;
    }
  }

  // Results in input numbering (after exportResults()): the vertex each collapsed vertex merged into (-1: alive), the
  // surviving faces and their current corners, and the current positions (writePositions).
  std::vector<int32_t> parent;
  std::vector<uint8_t> faceAlive_;
  std::vector<uint32_t> gfv_;  // input face corner 3F+k -> input vertex
  std::vector<uint32_t> collapsed;  // the collapsed vertices (parent >= 0), increasing
  // Writes the output positions: out[vertexMap[v]] for every surviving vertex v (vertexMap: input -> output id),
  // the input's points copied in the runs between collapsed vertices, then the loop's positions of its region.
  void writePositions(const int32_t* vertexMap, OpenMesh::Vec3d* out) const {
    const OpenMesh::Vec3d* ip = iom_.points();
    uint32_t from = 0;
    for (size_t i = 0; i <= collapsed.size(); ++i) {
      const uint32_t to = i < collapsed.size() ? collapsed[i] : uint32_t(iom_.n_vertices());
      if (to > from) std::memcpy(out + vertexMap[from], ip + from, (to - from) * sizeof(OpenMesh::Vec3d));
      from = to + 1;
    }
    for (size_t l = 0; l < gV_.size(); ++l)
      if (parentL_[l] < 0) out[vertexMap[gV_[l]]] = P_[l];
  }
  size_t activeFaces() const { return gF_.size(); }  // F1 (see init)

 private:
  const Vec3& P(uint32_t v) const { return P_[v]; }

  // The loop works on the active region only: the free vertices and their neighbours (V1), every face touching V1
  // (F1) and the corners of F1, renumbered (local ids: faces in input order, vertices in order of first use by those
  // faces, edges by their first corner, see above). Nothing outside can change or matter: a face with no V1 corner
  // has three locked corners, is never deleted nor moved, and its edges are never collapsible; the neighbours of a
  // free vertex stay in V1 after any collapse; every one-ring the loop reads for a decision (those of the free
  // vertices and of their neighbours) is complete in F1 (corners of F1 outside V1 have partial lists: only walked to
  // flag edges, whose missing ones are outside F1 and never collapsible). On the eztree oaks ~5-9% of the vertices
  // are free, so this cuts the set-up (first touch of fresh memory dominates it) and the cache footprint of the loop.
  void init() {
    const size_t nv = iom_.n_vertices(), nf = iom_.n_faces(), ne = iom_.n_edges();
    const uint8_t* macro = in_.macro.values().data();
    // Input pass: corners (in the order of halfedge_handle(f)), locks. A vertex is locked if it touches a
    // sub-resolution face, has a boundary halfedge (OpenMesh's is_boundary(v) || !is_manifold(v): an
    // outgoing boundary halfedge exists then, and a non-manifold vertex has at least two) or has no face.
    gfv_.resize(3 * nf);
    faceAlive_.assign(nf, 1);
    enum : uint8_t { kLocked = 1, kHasFace = 2, kActive = 4 };
    std::vector<uint8_t> vs(nv, 0);
    // rec.inGeometry and rec.inUv (= in.topologyHashes()) from the same pass (no deleted faces: checked), unless
    // the input's are memoized; then memoized on the input (a replay over a mesh sharing its topology, such as the
    // same geometry baked, then checks it for free).
    const OpenMesh::Vec2f* itc = iom_.htexcoords2D();
    TopologyHashes hashes;
    const bool memo = in_.memoizedTopologyHashes(&hashes);
    std::optional<TopologyHasher> th;
    if (!memo) th.emplace(nv, iom_.points(), nf);
    // Plain pointers and locals in the pass: its byte stores (vs) may alias anything, so members and the
    // counter would be reloaded and stored at every corner otherwise. The kernel's records are read as plain
    // arrays where OpenMesh stores them so (visitKernel; 7% of the set-up on oak_medium), through its accessors
    // otherwise. The pass is instantiated for each, with and without hashing.
    {
      uint32_t* gfv = gfv_.data();
      uint8_t* vsp = vs.data();
      size_t macroFaces = 0;
      // acc: KernelRecords or KernelAccessors (connectivity.hpp). A vertex with a boundary halfedge is the
      // to-vertex of an interior one whose opposite is on the boundary (the opposite of its outgoing boundary
      // halfedge): locking to-vertices finds them all.
      // Hashing: the corner UVs of a block of faces are gathered, then hashed with the block's gfv.
      constexpr size_t kBlock = 1024;
      OpenMesh::Vec2f uvb[3 * kBlock];
      auto pass = [&](auto hash, const auto& acc) {
        for (size_t b = 0; b < nf; b += kBlock) {
          const size_t e = std::min(nf, b + kBlock);
          for (size_t f = b; f < e; ++f) {
            const int32_t h0 = acc.faceHe(f);
            const int32_t hs[3] = {h0, acc.next(h0), acc.prev(h0)};  // a triangle: no chain of next loads
            const uint8_t lockAll = macro[f] ? 0 : kLocked;
            macroFaces += macro[f] != 0;
            for (uint32_t k = 0; k < 3; ++k) {
              const int32_t h = hs[k];
              const uint32_t v = uint32_t(acc.to(h));
              gfv[3 * f + k] = v;
              if constexpr (decltype(hash)::value) uvb[3 * (f - b) + k] = itc[h];
              uint8_t add = kHasFace | lockAll;
              if (acc.oppFace(h) < 0) add |= kLocked;
              vsp[v] |= add;
            }
          }
          if constexpr (decltype(hash)::value) th->corners(gfv + 3 * b, uvb, 3 * (e - b));
        }
      };
      visitKernel(iom_, opt_.kernelAccessors, [&](const auto& acc) {
        if (memo) pass(std::false_type{}, acc);
        else pass(std::true_type{}, acc);
      });
      st_.macroFaces += macroFaces;
    }
    if (!memo) hashes = th->digest(), in_.memoizeTopologyHashes(hashes);
    rec_.inGeometry = hashes.geometry, rec_.inUv = hashes.uv;
    for (size_t v = 0; v < nv; ++v) {
      if (!(vs[v] & kHasFace)) vs[v] |= kLocked;
      (vs[v] & kLocked ? st_.lockedVertices : st_.freeVertices)++;
    }
    for (size_t f = 0; f < nf; ++f) {
      const uint32_t* c = &gfv_[3 * f];
      if (!(vs[c[0]] & vs[c[1]] & vs[c[2]] & kLocked)) vs[c[0]] |= kActive, vs[c[1]] |= kActive, vs[c[2]] |= kActive;
    }
    // Local vertex ids in order of first use by the F1 faces (not input order): a face's corners and a vertex's
    // neighbours then mostly sit close together in the per-vertex arrays, whatever the input's vertex order.
    // Nothing the loop decides depends on the vertex numbering (edge ids and every walk follow face order; the
    // results are written back in input ids), so this changes no output byte.
    gF_.reserve(nf), gV_.reserve(nv);  // untouched capacity costs no page faults
    vLocal_.assign(nv, kNone);
    for (size_t f = 0; f < nf; ++f) {
      const uint32_t* c = &gfv_[3 * f];
      if (!((vs[c[0]] | vs[c[1]] | vs[c[2]]) & kActive)) continue;
      gF_.push_back(uint32_t(f));
      for (uint32_t k = 0; k < 3; ++k)
        if (vLocal_[c[k]] == kNone) vLocal_[c[k]] = uint32_t(gV_.size()), gV_.push_back(c[k]);
    }
    const size_t nl = gV_.size(), nfl = gF_.size();
    // Local structure: corners, opposite halfedges (kNone: boundary, or outside F1, which only happens on an
    // edge with no V1 endpoint, never queried), edges numbered by their first corner in face order.
    // One walk of the input halfedges: the second corner met on an edge is the opposite of the first (an
    // OpenMesh edge has at most two faces); an edge met once is a boundary or has its other face outside F1.
    fv_.resize(4 * nfl), opp_.assign(4 * nfl, kNone), edgeOf_.resize(4 * nfl);
    std::vector<uint32_t> eLocal(ne, kNone), count(nl, 0);
    heOf_.clear(), heOf_.reserve(3 * nfl / 2 + 16);
    for (size_t lf = 0; lf < nfl; ++lf) {
      HH h = iom_.halfedge_handle(FH(int(gF_[lf])));
      for (uint32_t k = 0; k < 3; ++k) {
        const uint32_t he = cornerOf(lf, k), v = vLocal_[gfv_[3 * size_t(gF_[lf]) + k]];
        fv_[he] = v, ++count[v];
        uint32_t& le = eLocal[uint32_t(h.idx()) >> 1];
        if (le == kNone) {  // edges ranked by their first corner in face order (see above), which represents it
          le = uint32_t(heOf_.size()), heOf_.push_back(he);
        } else {
          const uint32_t first = heOf_[le];
          opp_[he] = first, opp_[first] = he;
        }
        edgeOf_[he] = le;
        h = iom_.next_halfedge_handle(h);
      }
    }
    const uint32_t nel = uint32_t(heOf_.size());
    vf_.init(count);
    for (uint32_t f = 0; f < nfl; ++f)
      for (uint32_t k = 0; k < 3; ++k) vf_.add(fv_[cornerOf(f, k)], cornerOf(f, k));
    mark_.assign(nl, 0);
    P_.resize(nl);
    locked_.resize(nl);
    for (size_t l = 0; l < nl; ++l) P_[l] = iom_.point(VH(int(gV_[l]))), locked_[l] = vs[gV_[l]] & kLocked;
    quad_.assign(nl, Quadric());
    parentL_.assign(nl, -1);
    faceAliveL_.assign(nfl, 1);
    // Quadrics from the macro-surface faces only (sub-resolution geometry is not part of the surface), in
    // input face order (faces outside F1 have three locked corners: skipped before as well).
    const bool vol = opt_.placement == Placement::Volume;
    if (vol) N_.resize(nfl);
    for (size_t fi = 0; fi < nfl; ++fi) {
      const uint32_t* c = &fv_[cornerOf(fi, 0)];
      const uint32_t a = c[0], b = c[1], cc = c[2];
      if (vol) N_[fi] = cross(P(b) - P(a), P(cc) - P(a));
      if (!macro[gF_[fi]]) continue;
      if (locked_[a] && locked_[b] && locked_[cc]) continue;  // never part of a collapse cost
      Vec3 n = vol ? N_[fi] : cross(P(b) - P(a), P(cc) - P(a));
      const double len = n.norm();
      if (!(len > 0)) continue;
      n /= len;
      const double d = -dot(n, P(a)), w = 0.5 * len;
      for (uint32_t v : {a, b, cc}) quad_[v].addPlane(n, d, w);
    }
    es_.assign(nel, EdgeState());
    ef_.assign(nel, 0);
    heap_.init(nel, opt_.linearQueue);
    if (vol)
      vsum_.assign(nl, Vec3(kStale, 0, 0));  // computed on first use (sums())
    for (uint32_t e = 0; e < nel; ++e) {
      if (heOf_[e] == kNone) continue;
      if ((e & 16383) == 16383) intr_.checkpoint(0.f);
      const double c = evalEdge(e);
      if (std::isfinite(c)) heap_.append(e, c);
    }
    heap_.heapify();
  }

 public:
  // Writes the results back in input numbering (parent, faceAlive_, gfv_).
  void exportResults() {
    parent.assign(iom_.n_vertices(), -1);
    collapsed.clear();
    for (size_t l = 0; l < gV_.size(); ++l)
      if (parentL_[l] >= 0) parent[gV_[l]] = int32_t(gV_[size_t(parentL_[l])]), collapsed.push_back(gV_[l]);
    std::sort(collapsed.begin(), collapsed.end());
    for (size_t lf = 0; lf < gF_.size(); ++lf) {
      const uint32_t F = gF_[lf];
      if (!faceAliveL_[lf]) {
        faceAlive_[F] = 0;
        continue;
      }
      for (uint32_t k = 0; k < 3; ++k) gfv_[3 * size_t(F) + k] = gV_[fv_[cornerOf(lf, k)]];
    }
  }

 private:
  // The volume sum X_v of v, recomputed from its current faces if a collapse touched its one-ring since (lazy:
  // the same values as recomputing after every collapse, as X_v is a function of the current one-ring; only
  // place() reads it, for free vertices). A stale sum holds kStale (NaN) in its first component: the validity
  // flag shares the sum's cache line.
  static constexpr double kStale = std::numeric_limits<double>::quiet_NaN();
  void invalidateSums(uint32_t v) { vsum_[v][0] = kStale; }
  const Vec3& sums(uint32_t v) {
    if (std::isnan(vsum_[v][0])) updateSums(v);
    return vsum_[v];
  }
  void updateSums(uint32_t v) {
    double X0 = 0, X1 = 0, X2 = 0;  // scalar accumulators (registers)
    const uint32_t n = vf_.size(v);
    const uint32_t* fs = vf_.data(v);
    for (uint32_t i = 0; i < n; ++i) {
      const Vec3& nf = N_[faceOf(fs[i])];
      X0 += nf[0], X1 += nf[1], X2 += nf[2];
    }
    vsum_[v] = Vec3(X0, X1, X2);
  }

  // Calls fn(edge) for every edge incident to v (each once: interior edges through the face where
  // they leave v, boundary edges also through the face where they enter v).
  template <class Fn>
  void forEachEdge(uint32_t v, Fn&& fn) const {
    forEachEdgeOther(v, [&](uint32_t e, uint32_t) { fn(e); });
  }
  // As forEachEdge, with the edge's other endpoint: fn(edge, u).
  template <class Fn>
  void forEachEdgeOther(uint32_t v, Fn&& fn) const {
    const uint32_t n = vf_.size(v);
    const uint32_t* fs = vf_.data(v);
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t hin = fs[i];
      fn(edgeOf_[nxt(hin)], fv_[nxt(hin)]);
      if (opp_[hin] == kNone) fn(edgeOf_[hin], fv_[prv(hin)]);
    }
  }
  // Calls fn(u) for every neighbour u of v (once per incident edge).
  template <class Fn>
  void forEachNeighbor(uint32_t v, Fn&& fn) const {
    forEachEdgeOther(v, [&](uint32_t, uint32_t u) { fn(u); });
  }

  // Computes the placement and cost of collapsing e; stores them. +inf if e cannot be collapsed.
  double evalEdge(uint32_t e) {
    const uint32_t h0 = heOf_[e];
    const uint32_t a = fv_[prv(h0)], b = fv_[h0];
    const bool la = locked_[a], lb = locked_[b];
    if ((la && lb) || (P(a) - P(b)).sqrnorm() > r2_) return es_[e].cost = std::numeric_limits<double>::infinity();
    ++st_.evaluations;
    Quadric q = quad_[a];
    q += quad_[b];
    Vec3 p;
    if (la) {
      ef_[e] |= kDir, p = P(a);  // collapse b into locked a
    } else if (lb) {
      ef_[e] &= uint8_t(~kDir), p = P(b);
    } else {
      ef_[e] &= uint8_t(~kDir);
      p = place(q, a, b, h0);
    }
    es_[e].pos = p;
    return es_[e].cost = q.eval(p);
  }

  // QEM-optimal placement (regularised toward the midpoint m along the quadric's null space), optionally
  // constrained to preserve the enclosed volume (Lindstrom & Turk 1998): g·(v-m) = h.
  Vec3 place(const Quadric& q, uint32_t a, uint32_t b, uint32_t hab) {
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
    const Sym3Solver H(h00, q.a01, q.a02, h11, q.a12, h22);
    if (!H.solve(rhs, x)) return m;
    if (opt_.placement == Placement::Volume) {
      // Constraint g.(v - m) = hv with, relative to m, g = sum over the surviving faces (v, u, w) of
      // (u-m)x(w-m) and hv = sum over all faces of a or b of det(v-m, u-m, w-m) (6x the old volume).
      // From the vertex sums (fans of a and b, both closed): hv = (a-m).X_a + (b-m).X_b (the two shared faces,
      // in both fans, have det = 0 as a-m = -(b-m): nothing to correct) and g = X_a + X_b minus the shared
      // faces' terms seen from a and from b: for the face (a, b, x_l) of hab they sum to (x_l-m)x(a-b), for the
      // opposite face (b, a, x_r) to -(x_r-m)x(a-b).
      const Vec3 &Xa = sums(a), &Xb = sums(b);
      const Vec3 d = P(a) - P(b);
      double hv = dot(P(a) - m, Xa) + dot(P(b) - m, Xb);
      Vec3 g = Xa + Xb - cross(P(fv_[nxt(hab)]) - m, d);
      if (opp_[hab] != kNone) g += cross(P(fv_[nxt(opp_[hab])]) - m, d);
      // Area scale of the degeneracy guard |g|^2 > 1e-12 scale^2 (g is an area vector): twice the area the merged
      // quadric stands for (the faces of a and b, collapsed ones included), no per-face norm needed.
      const double scale = 2 * q.area;
      const double gg = g.sqrnorm();
      if (gg > 1e-12 * scale * scale && scale > 0) {
        Vec3 y;  // H^-1 g
        if (H.solve(g, y)) {
          const double gy = dot(g, y);
          if (gy > 0) {
            const double lambda = (dot(g, x) - hv) / gy;
            x -= lambda * y;
          }
        }
      }
    }
    return m + x;
  }

  // Link condition for the interior halfedge h (Dey et al.: Lk(from) n Lk(to) = Lk(edge) = {vl, vr}): the vertex
  // part as OpenMesh's TriConnectivity::is_collapse_ok, plus its edge part, which is_collapse_ok leaves out: the
  // links may not share the edge (vl, vr), i.e. faces (from, vl, vr) and (to, vl, vr) may not both exist (an edge
  // of a tetrahedron, whose collapse leaves two coincident faces on the same three vertices). `from` is free (a
  // closed manifold fan), so (from, vl, vr) exists exactly when its fan is fl, (from, vl, vr), fr: valence 3.
  bool linkOk(uint32_t h) {
    const uint32_t ho = opp_[h];
    const uint32_t from = fv_[prv(h)], to = fv_[h];
    const uint32_t vl = fv_[nxt(h)], vr = fv_[nxt(ho)];
    if (vl == vr) return false;
    if (vf_.size(from) == 3 && hasFaceWith(to, vl, vr)) return false;  // the edge part (see above)
    // A triangle whose two other edges are both on the boundary would leave a dangling edge.
    if (opp_[nxt(h)] == kNone && opp_[prv(h)] == kNone) return false;
    if (opp_[nxt(ho)] == kNone && opp_[prv(ho)] == kNone) return false;
    // Two boundary vertices joined by an interior edge (from is interior here: cannot happen, checked anyway).
    if (++markStamp_ == 0) std::fill(mark_.begin(), mark_.end(), 0), markStamp_ = 1;
    const uint32_t s = markStamp_;
    forEachNeighbor(to, [&](uint32_t u) { mark_[u] = s; });
    bool ok = true;
    forEachNeighbor(from, [&](uint32_t u) {
      if (mark_[u] == s && u != vl && u != vr) ok = false;
    });
    return ok;
  }
  // Whether one of v's faces has the corners u and w (besides v).
  bool hasFaceWith(uint32_t v, uint32_t u, uint32_t w) const {
    const uint32_t n = vf_.size(v);
    const uint32_t* fs = vf_.data(v);
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t* c = &fv_[cornerOf(faceOf(fs[i]), 0)];
      if ((c[0] == u || c[1] == u || c[2] == u) && (c[0] == w || c[1] == w || c[2] == w)) return true;
    }
    return false;
  }

  // No edge from p to a neighbour of v other than `other` longer than r.
  bool lengthsOk(uint32_t v, uint32_t other, const Vec3& p) const {
    const uint32_t n = vf_.size(v);
    const uint32_t* fs = vf_.data(v);
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t hin = fs[i];
      const uint32_t b = fv_[nxt(hin)];
      if (b != other && (p - P(b)).sqrnorm() > r2_) return false;
      if (opp_[hin] == kNone) {  // boundary edge entering v: its other end is a neighbour too
        const uint32_t w = fv_[prv(hin)];
        if (w != other && (p - P(w)).sqrnorm() > r2_) return false;
      }
    }
    return true;
  }
  // tryCollapse's length test for the edge e at its stored placement (true for a boundary edge: tryCollapse
  // rejects those itself).
  bool lengthsLegal(uint32_t e) const {
    const uint32_t h = ef_[e] & kDir ? opp_[heOf_[e]] : heOf_[e];
    if (h == kNone || opp_[h] == kNone) return true;
    const uint32_t from = fv_[prv(h)], to = fv_[h];
    const Vec3& p = es_[e].pos;
    return lengthsOk(from, to, p) && (p == P(to) || lengthsOk(to, from, p));
  }
  // Queues e with key c (finite), unless it fails the length test now: it is then flagged rejected (kRej) and
  // left out of the heap. Nothing is lost: the test reads only e's placement and the positions and one-rings of
  // its endpoints' neighbours, and every collapse that changes one of those re-evaluates e (it is an edge of the
  // vertex collapsed into) or re-queues it (an edge of one of that vertex's neighbours, see tryCollapse). Without
  // this, the edge is popped later and rejected by the same test on the same state.
  void queue(uint32_t e, double c) {
    if (lengthsLegal(e)) return heap_.set(e, c);
    heap_.remove(e);
    ef_[e] = uint8_t((ef_[e] & ~kRejMask) | kRej);
    ++st_.rejectedLength;
  }

  bool tryCollapse(uint32_t e, double cost, bool dryRun) {
    const uint32_t h = ef_[e] & kDir ? opp_[heOf_[e]] : heOf_[e];
    ownTooLong_ = false;
    if (h == kNone || opp_[h] == kNone) return ++st_.rejectedLink, false;  // boundary edge (never free)
    const uint32_t from = fv_[prv(h)], to = fv_[h];
    const Vec3 p = es_[e].pos;
    if ((P(from) - P(to)).sqrnorm() > r2_) return ownTooLong_ = true, ++st_.rejectedLength, false;
    if (cost > maxErr2_ * (quad_[from].area + quad_[to].area)) return ++st_.rejectedError, false;
    const uint32_t fl = faceOf(h), fr = faceOf(opp_[h]);
    // Lengths first (the common rejection, and cheap; the very test queue() applies), then flips.
    if (!lengthsLegal(e)) return ++st_.rejectedLength, false;
    faces_.clear(), aBefore_.clear(), aAfter_.clear(), nNew_.clear();
    for (uint32_t f : {fl, fr}) {
      faces_.push_back(f);
      aBefore_.push_back(faceArea(f));
      aAfter_.push_back(0.0);
    }
    const bool moveTo = !(p == P(to));
    int bad = 0;  // 2: flip
    auto visit = [&](uint32_t v) {
      const Vec3 pv = P(v);
      const uint32_t n = vf_.size(v);
      const uint32_t* fs = vf_.data(v);
      for (uint32_t i = 0; i < n; ++i) {
        const uint32_t hin = fs[i], f = faceOf(hin);
        if (f == fl || f == fr) continue;
        const Vec3 pb = P(fv_[nxt(hin)]), pc = P(fv_[prv(hin)]);
        const Vec3 nOld = cross(pb - pv, pc - pv), nNew = cross(pb - p, pc - p);
        const double so = nOld.sqrnorm(), sn = nNew.sqrnorm();
        if (so > 0 && (!(dot(nOld, nNew) > 0) || !(sn > 1e-24 * so))) {
          bad = 2;
          return;
        }
        faces_.push_back(f);
        aBefore_.push_back(0.5 * std::sqrt(so));
        aAfter_.push_back(0.5 * std::sqrt(sn));
        if (!N_.empty()) nNew_.push_back(nNew);
      }
    };
    visit(from);
    if (!bad && moveTo) visit(to);
    if (bad == 2) return ++st_.rejectedFlip, false;
    prefetchNext(false);
    if (!linkOk(h)) return ++st_.rejectedLink, false;
    if (dryRun) return true;

    // Pre-filtering weights (eq. 4.11) for this collapse, appended to the record.
    CollapseOp op;
    op.from = gV_[from], op.to = gV_[to];  // the record speaks input ids
    op.pos[0] = p[0], op.pos[1] = p[1], op.pos[2] = p[2];
    op.first = uint32_t(rec_.entryFace.size());
    if (prefilterWeights(aBefore_.data(), aAfter_.data(), faces_.size(), cw_)) {
      op.nL = uint32_t(cw_.lIdx.size()), op.nG = uint32_t(cw_.gIdx.size());
      for (size_t k = 0; k < cw_.lIdx.size(); ++k) {
        rec_.entryFace.push_back(gF_[faces_[cw_.lIdx[k]]]);
        rec_.entryWeight.push_back(float(cw_.c[k]));
      }
      for (size_t k = 0; k < cw_.gIdx.size(); ++k) {
        rec_.entryFace.push_back(gF_[faces_[cw_.gIdx[k]]]);
        rec_.entryWeight.push_back(float(cw_.a[k]));
      }
    }
    rec_.ops.push_back(op);
    if (attrs_) applyOp(rec_, rec_.ops.back(), attrs_->data());

    collapse(h);
    P_[to] = p;
    // The moved faces' vector areas (volume placement): those of `from` (now corners of `to`) and, if `to` moved,
    // those of `to`; every other face keeps its corners' positions.
    for (size_t i = 0; i < nNew_.size(); ++i) N_[faces_[2 + i]] = nNew_[i];
    quad_[to] += quad_[from];
    parentL_[from] = int32_t(to);
    ++st_.collapses;

    // Edges around `to`: new quadric and neighbourhood -> re-evaluate. Edges around its neighbours:
    // their legality may have changed (rejected ones are re-queued if they pass the length test, re-evaluated
    // first under volume placement) and, for volume placement, their placement too (those in the heap are marked
    // dirty: re-evaluated when popped).
    // Lazy update: if the edge is in the heap with a key <= its new cost (the common case, quadrics
    // only grow), keep that entry and mark the edge dirty: it is re-evaluated when popped.
    const bool vol = opt_.placement == Placement::Volume;
    if (vol) {
      invalidateSums(to);
      forEachNeighbor(to, [&](uint32_t n) { invalidateSums(n); });
    }
    // The edges of `to` and their other ends (= forEachEdge / forEachNeighbor order), their data
    // prefetched first: the loads of the evaluations below then overlap instead of missing one by one.
    ring_.clear();
    forEachEdgeOther(to, [&](uint32_t k, uint32_t n) {
      ring_.push_back({k, n});
      __builtin_prefetch(&heOf_[k]), __builtin_prefetch(&es_[k]), heap_.prefetch(k);
      __builtin_prefetch(&quad_[n]), __builtin_prefetch(reinterpret_cast<const char*>(&quad_[n]) + 64);
      __builtin_prefetch(&P_[n]), vf_.prefetch(n);
      if (vol) __builtin_prefetch(&vsum_[n]);
    });
    for (const auto& [k, n] : ring_) heap_.prefetchItem(k), vf_.prefetchList(n);  // second level
    if (vol)  // third: the vector areas of the neighbours' faces, which their (stale) volume sums add up
      for (const auto& rn : ring_) {
        const uint32_t n = rn.second, cnt = vf_.size(n);
        const uint32_t* fs = vf_.data(n);
        for (uint32_t i = 0; i < cnt; ++i) __builtin_prefetch(&N_[faceOf(fs[i])]);
      }
    for (const auto& [k, n] : ring_) {
      ef_[k] &= uint8_t(~(kRejMask | kDirty));
      const double c = evalEdge(k);
      if (!std::isfinite(c)) heap_.remove(k);
      else heap_.set(k, c);
    }
    prefetchNext(true);
    for (const auto& rn : ring_) {  // the 2-ring's halfedge data, all requested before the walk below
      const uint32_t n = rn.second, cnt = vf_.size(n);
      const uint32_t* fs = vf_.data(n);
      for (uint32_t i = 0; i < cnt; ++i)
        __builtin_prefetch(&fv_[fs[i]]), __builtin_prefetch(&edgeOf_[fs[i]]), __builtin_prefetch(&opp_[fs[i]]);
    }
    for (const auto& rn : ring_) {
      const uint32_t n = rn.second;
      forEachEdgeOther(n, [&](uint32_t k, uint32_t other) {
        if (other == to) return;  // edges of `to`: re-evaluated above
        // An edge with a locked end is placed at that end: its placement and cost do not depend on the
        // volume sums that just changed, so re-evaluating it would give the same key (not marked).
        const bool vol2 = vol && !locked_[n] && !locked_[other];
        const uint8_t fk = ef_[k];
        if ((fk & kRejMask) == kRej) {  // kRejOwn = the edge itself is too long: only moving an endpoint can change that
          // Out of the heap since its rejection; re-queued if it passes the length test now. Its placement may
          // have changed (volume sums): then it is evaluated first (back in the heap dirty at its old key instead,
          // most failed the length test again when popped: spot at r = 0.03 diagonal, 15.4k pops against 11.4k).
          ef_[k] = uint8_t(fk & kDir);
          const double c = vol2 ? evalEdge(k) : es_[k].cost;
          if (std::isfinite(c)) queue(k, c);
        } else if (vol2) {
          ef_[k] = uint8_t(fk | kDirty);
        }
      });
    }
    return true;
  }

  // Prefetch of the next top's data (see run()): its halfedge's face and opposite (!endpoints), or its endpoints'
  // positions, quadrics, volume sums and face lists.
  void prefetchNext(bool endpoints) const {
    if (next_ == kNone) return;
    const uint32_t h = heOf_[next_];
    if (h == kNone) return;
    if (!endpoints) {
      __builtin_prefetch(&fv_[h]), __builtin_prefetch(&opp_[h]);
      return;
    }
    for (uint32_t v : {fv_[prv(h)], fv_[h]}) {
      __builtin_prefetch(&P_[v]), __builtin_prefetch(&quad_[v]), __builtin_prefetch(reinterpret_cast<const char*>(&quad_[v]) + 64);
      vf_.prefetch(v);
      if (!vsum_.empty()) __builtin_prefetch(&vsum_[v]);
    }
  }

  // Collapses the interior halfedge h (from -> to): deletes its two faces, merges the edge pairs
  // (from, x) / (to, x) of the two deleted faces into the (to, x) edge, and moves from's faces to `to`.
  void collapse(uint32_t h) {
    const uint32_t ho = opp_[h];
    const uint32_t from = fv_[prv(h)], to = fv_[h];
    const uint32_t fl = faceOf(h), fr = faceOf(ho);
    const uint32_t hn = nxt(h), hp = prv(h), hon = nxt(ho), hop = prv(ho);
    const uint32_t xl = fv_[hn], xr = fv_[hon];
    auto merge = [&](uint32_t keepHe, uint32_t dropHe) {
      // keepHe (in the deleted face) lies on the surviving edge (to, x); dropHe on the dying (from, x).
      const uint32_t E = edgeOf_[keepHe], D = edgeOf_[dropHe];
      const uint32_t a = opp_[keepHe], b = opp_[dropHe];
      if (a != kNone) opp_[a] = b;
      if (b != kNone) opp_[b] = a, edgeOf_[b] = E;
      heOf_[E] = b != kNone ? b : a;
      heOf_[D] = kNone;
      heap_.remove(D);
    };
    merge(hn, hp);   // fl: (to, xl) keeps, (xl, from) drops
    merge(hop, hon); // fr: (xr, to) keeps, (from, xr) drops
    heOf_[edgeOf_[h]] = kNone;
    heap_.remove(edgeOf_[h]);
    faceAliveL_[fl] = faceAliveL_[fr] = 0;
    vf_.removeFace(to, fl), vf_.removeFace(to, fr), vf_.removeFace(xl, fl), vf_.removeFace(xr, fr);
    tmp_.assign(vf_.data(from), vf_.data(from) + vf_.size(from));
    for (uint32_t c : tmp_) {  // from's corners become to's (same corner of the same face)
      if (faceOf(c) == fl || faceOf(c) == fr) continue;
      fv_[c] = to;
      vf_.add(to, c);
    }
    vf_.clear(from);
  }

  double faceArea(uint32_t f) const {
    const uint32_t* c = &fv_[cornerOf(f, 0)];
    const Vec3 &a = P(c[0]), &b = P(c[1]), &cc = P(c[2]);
    return 0.5 * cross(b - a, cc - a).norm();
  }

  const Mesh& in_;
  const TriMesh& iom_;
  const Options& opt_;
  Stats& st_;
  Interrupter& intr_;
  CollapseRecord& rec_;
  std::vector<double>* attrs_;
  double r2_ = 0, maxErr2_ = 0;
  bool ownTooLong_ = false;
  uint32_t next_ = kNone;  // the heap's top after the current pop (prefetch only)
  // Active region (local ids, see init()): local -> input vertex / face, input vertex -> local (kNone: outside).
  std::vector<uint32_t> gV_, gF_, vLocal_;
  std::vector<Vec3> P_;       // current positions
  std::vector<uint32_t> fv_;  // halfedge/corner 4f+k -> vertex
  std::vector<int32_t> parentL_;
  std::vector<uint8_t> faceAliveL_;
  std::vector<uint32_t> opp_, edgeOf_, heOf_;
  VertexCorners vf_;
  std::vector<uint32_t> mark_, tmp_;
  uint32_t markStamp_ = 0;
  // Per-edge state, packed (one cache line per edge).
  struct EdgeState {
    Vec3 pos{0, 0, 0};  // placement of the collapse
    double cost = 0;    // its QEM cost (+inf: not collapsible)
  };
  std::vector<EdgeState> es_;  // 32 bytes per edge
  // Per-edge flags, kept apart from es_ so that the 2-ring scan after a collapse reads one byte per edge, and
  // in one byte (one cache line for the flags of 64 neighbouring edges, where three arrays were three):
  // kDir: collapse along the opposite of heOf_; rejection (kRejMask): kRej illegal at last try, kRejOwn the
  // edge itself too long; kDirty: placement may be stale (volume), re-evaluate when popped.
  enum : uint8_t { kRej = 1, kRejOwn = 2, kRejMask = 3, kDirty = 4, kDir = 8 };
  std::vector<uint8_t> ef_;
  std::vector<uint8_t> locked_;
  std::vector<Quadric> quad_;
  EdgeHeap heap_;
  std::vector<Vec3> vsum_;  // X_v (volume placement only; kStale: recompute)
  // Per face f = (a, b, c) its doubled vector area (b-a)x(c-a) (from whichever corner last moved: the same vector
  // from any corner up to rounding), volume placement only: X_v is the sum of N_ over v's faces, no walk of its
  // corners' positions.
  std::vector<Vec3> N_, nNew_;
  std::vector<uint32_t> faces_;
  std::vector<std::pair<uint32_t, uint32_t>> ring_;  // (edge, other end) around the vertex just collapsed into
  std::vector<double> aBefore_, aAfter_;
  CompactWeights cw_;
};

}  // namespace

std::shared_ptr<CollapseRecord> simplifyMacroSurfaces(const Mesh& in, const Options& opt, Interrupter& intr, Stats* stats,
                                                      std::vector<double>* inlineAttrs) {
  if (!(opt.resolution > 0) || !std::isfinite(opt.resolution))
    throw ParamError("resolution", "must be a finite number > 0 (world units)");
  const TriMesh& iom = in.om();
  if (iom.n_vertices() > uint64_t(INT32_MAX) || iom.n_faces() > uint64_t(INT32_MAX) / 3)
    throw InputError("Simplify: mesh too large (" + std::to_string(iom.n_faces()) + " faces)", in.sourceName);
  {  // through the property arrays (the skipping iterators and per-element accessors cost ~20 ns per element)
    const auto* vst = iom.property(iom.vertex_status_pph()).data_vector().data();
    const auto* fst = iom.property(iom.face_status_pph()).data_vector().data();
    unsigned bits = 0;  // the OR of every status word (no per-element test), then its deleted bit
    for (size_t v = 0, n = iom.n_vertices(); v < n; ++v) bits |= vst[v].bits();
    for (size_t f = 0, n = iom.n_faces(); f < n; ++f) bits |= fst[f].bits();
    if (bits & OpenMesh::Attributes::DELETED)
      throw InputError("Simplify: input mesh has deleted elements (not garbage collected)", in.sourceName);
  }
  if (inlineAttrs && inlineAttrs->size() != iom.n_faces() * kChannels)
    throw ComputeError("simplifyMacroSurfaces: inline attribute array has the wrong size");
  if (const int64_t v = firstNonFiniteVertex(iom); v >= 0)
    throw InputError("Simplify: vertex " + std::to_string(v) + " has a non-finite position", in.sourceName);

  Stats localStats;
  Stats& st = stats ? *stats : localStats;
  st = Stats();
  st.inputFaces = iom.n_faces();

  auto rec = std::make_shared<CollapseRecord>();
  rec->inVertices = uint32_t(iom.n_vertices());
  rec->inFaces = uint32_t(iom.n_faces());
  // rec->inGeometry and rec->inUv (= in.topologyHashes()) are computed by the Simplifier from its corner pass.
  rec->resolution = opt.resolution;

  Simplifier s(in, opt, st, intr, *rec, inlineAttrs);
  s.run();
  s.exportResults();
  intr.checkpoint(0.99f);

  // Output geometry: surviving vertices and faces in input order, corners in the input's order.
  const size_t nv = iom.n_vertices(), nf = iom.n_faces();
  // vertexMap: the surviving vertices numbered in input order, then each collapsed vertex mapped to its root's id
  // (the parent chains run through collapsed vertices only: path-compressed in place, not used afterwards).
  rec->vertexMap.resize(nv);
  int32_t* vmap = rec->vertexMap.data();
  const int32_t* par0 = s.parent.data();
  int32_t nvo = 0;
  for (size_t v = 0; v < nv; ++v) {
    const bool alive = par0[v] < 0;
    vmap[v] = alive ? nvo : -1, nvo += alive;
  }
  std::vector<int32_t>& par = s.parent;
  for (const uint32_t v : s.collapsed) {
    int32_t r = int32_t(v);
    while (par[r] >= 0) r = par[r];
    for (int32_t w = int32_t(v); par[w] >= 0;) {
      const int32_t n = par[w];
      par[w] = r, w = n;
    }
    vmap[v] = vmap[r];
    if (vmap[r] < 0) throw ComputeError("Simplify: internal error, vertex " + std::to_string(v) + " lost");
  }
  size_t nfo = 0;
  for (size_t f = 0; f < nf; ++f) nfo += s.faceAlive_[f];
  auto geo = std::make_shared<Mesh>();
  TriMesh& om = geo->editOm();
  rec->faceMap.assign(nf, -1);
  rec->outFaceSource.resize(nfo);
  // Connectivity: exactly what OpenMesh's sequential add_face(c2, c0, c1) over the surviving faces in input
  // order gives (as deserializeMesh: the same edge/halfedge numbering, boundary links and vertex halfedges,
  // which the next level's edge ids depend on), computed by TriConnectivityBuilder (lodgraph/data/connectivity.hpp)
  // on plain arrays and written into the kernel in bulk (add_face itself was ~2 us per collapse on oak_film). The
  // per-face and per-corner data are written in the same pass over the faces, through plain arrays: output corner k
  // of face f is input corner k of F (its halfedge he[k] from addFace), so its UV is that input corner's.
  // If the input's connectivity is canonical (Mesh::connectivityIsCanonical: as read, loaded from the cache or
  // made by a Simplify), the components no collapse touched (most of a tree: leaves, untouched twigs) are copied
  // from it in runs of consecutive faces, shifted (TriConnectivityBuilder::copyRun): the same records as their
  // add_face calls, at a fraction of the cost. touched[v]: v is connected to a collapsed vertex, from a walk of the
  // touched components (a third of the cost of rebuilding them: 0.09 of 0.28 ms on spot, all touched), not tried
  // when the collapse loop's region F1 holds more than half the faces (as on a closed mesh), given up past two
  // thirds of the vertices. The output is the same bytes either way (tests/unit/test_simplify.cpp).
  std::vector<uint8_t> touched;
  bool copy = in.connectivityIsCanonical() && (2 * s.activeFaces() <= nf || opt.alwaysCopyUntouched);
  if (copy) {
    touched.assign(nv, 0);
    for (const uint32_t v : s.collapsed) touched[v] = 1;
    copy = TriConnectivityBuilder::markConnected(iom, touched.data(), opt.alwaysCopyUntouched ? nv : 2 * nv / 3);
  }
  std::vector<PlanRun> planRuns;  // the copied runs, in output faces: whole segments of the replay plan
  auto build = [&](bool copyUntouched) {
    planRuns.clear();
    TriConnectivityBuilder b(size_t(nvo), nfo);
    if (copyUntouched && !b.beginCopy(iom)) return false;
    FaceColumn<uint8_t>::Vector mac(nfo);
    FaceColumn<int32_t>::Vector src(nfo);
    // Halfedge UVs, (0, 0) where no corner writes one (boundary halfedges): sized up front to the builder's
    // reserve, 2 (F + V + 16) (exceeded when the Euler characteristic is below -16, e.g. genus > 9 or many holes:
    // then doubled), cut to the built count. Not filled first (Vec2f's default constructor leaves it as it is):
    // every halfedge is written when its edge is made, the face's own with its corner's UV, the other one with
    // (0, 0) (the boundary's value, overwritten if a later face takes that halfedge); copied runs' halfedges by
    // finishCopy.
    std::vector<OpenMesh::Vec2f> uv(2 * (nfo + size_t(nvo) + 16));
    const uint8_t* imac = in.macro.values().data();
    const int32_t* isrc = in.source.values().data();
    const OpenMesh::Vec2f* itc = iom.htexcoords2D();
    const uint8_t* alive = s.faceAlive_.data();
    int32_t* fmap = rec->faceMap.data();
    uint32_t* ofs = rec->outFaceSource.data();
    size_t f = 0, copied = 0;
    for (size_t F = 0; F < nf; ++F) {
      if (!alive[F]) continue;
      const uint32_t* c = &s.gfv_[3 * F];
      if (copyUntouched && !touched[c[0]]) {
        // A run of faces of untouched components (alive, unchanged): copied. A component is touched as a whole
        // (else the walk missed part of one: rebuild without copying).
        size_t G = F;
        for (; G < nf && alive[G]; ++G) {
          const uint32_t* cg = &s.gfv_[3 * G];
          if (touched[cg[0]]) break;
          if (touched[cg[1]] || touched[cg[2]]) return false;
        }
        if (!b.copyRun(int32_t(F), int32_t(G))) return false;
        planRuns.push_back({uint32_t(f), uint32_t(F), uint32_t(G - F)});
        if (b.halfedgeCount() > uv.size()) uv.resize(std::max(2 * uv.size(), b.halfedgeCount()));
        for (size_t g = F; g < G; ++g, ++f) {
          fmap[g] = int32_t(f), ofs[f] = uint32_t(g);
        }
        std::copy(imac + F, imac + G, mac.data() + (f - (G - F)));
        std::copy(isrc + F, isrc + G, src.data() + (f - (G - F)));
        copied += G - F;
        F = G - 1;
        continue;
      }
      if (copyUntouched && (!touched[c[1]] || !touched[c[2]])) return false;
      int32_t he[3];
      const int32_t made = int32_t(b.halfedgeCount());  // halfedges from here on are this face's new edges
      if (!b.addFace(vmap[c[2]], vmap[c[0]], vmap[c[1]], he))  // alive corners: vmap is their output id
        throw ComputeError("Simplify: internal error, output face from input face " + std::to_string(F) + " is not manifold");
      fmap[F] = int32_t(f);
      ofs[f] = uint32_t(F);
      mac[f] = imac[F];
      src[f] = isrc[F];
      if (b.halfedgeCount() > uv.size()) uv.resize(2 * b.halfedgeCount(), OpenMesh::Vec2f(0.f, 0.f));
      HH ih = iom.halfedge_handle(FH(int(F)));
      for (int k = 0; k < 3; ++k) {
        if (he[k] >= made) uv[size_t(he[k] ^ 1)] = OpenMesh::Vec2f(0.f, 0.f);
        uv[size_t(he[k])] = itc[ih.idx()];
        ih = iom.next_halfedge_handle(ih);
      }
      ++f;
    }
    if (copyUntouched && !b.finishCopy(rec->vertexMap.data(), fmap, touched.data(), uv.data())) return false;
    st.copiedFaces = copied;
    uv.resize(b.halfedgeCount());
    // The kernel's per-halfedge UV property takes the array built above before writeTo resizes the kernel, which
    // then finds it at its size (no fill of a vector thrown away).
    om.property(om.halfedge_texcoords2D_pph()).data_vector().swap(uv);
    b.writeTo(om);
    geo->macro.values().swap(mac);  // the macro / source columns take the arrays built above
    geo->source.values().swap(src);
    return true;
  };
  if (!build(copy)) build(false);
  geo->markConnectivityCanonical();
  geo->resizeAttributes();  // the default reflectance (macro and source are already sized)
  s.writePositions(vmap, om.property(om.points_pph()).data_vector().data());  // raw: set_point is 3 loads deep
  st.outputFaces = om.n_faces();
  st.outputVertices = om.n_vertices();
  rec->geometry = std::move(geo);
  rec->plan = buildReplayPlan(*rec, planRuns);
  return rec;
}

namespace {
void checkReplayInput(const CollapseRecord& rec, const Mesh& attributed) {
  const TriMesh& iom = attributed.om();
  if (iom.n_vertices() != rec.inVertices || iom.n_faces() != rec.inFaces)
    throw InputError("PrefilterReplay: input mesh has " + std::to_string(iom.n_vertices()) + " vertices / " +
                         std::to_string(iom.n_faces()) + " faces, the record expects " + std::to_string(rec.inVertices) +
                         " / " + std::to_string(rec.inFaces) + " (not the mesh that was simplified)",
                     attributed.sourceName);
  if (!rec.geometry) throw InputError("PrefilterReplay: record has no geometry");
}

// The output shares the record geometry's topology (connectivity, positions, corner UVs) and gets its own
// attribute columns. `ownUVs`: the attributed mesh's corner UVs differ from those the record was computed with
// (TopologyHashes::uv != rec.inUv, e.g. a UV edit): the output then gets its own topology with the attributed
// mesh's UVs on its corners (corner k of output face f from corner k of input face outFaceSource[f]); otherwise
// the record's corners already hold these very UVs (simplifyMacroSurfaces copied them from the same input corners).
std::shared_ptr<Mesh> replayUnchecked(const CollapseRecord& rec, const Mesh& attributed, bool ownUVs, Interrupter& intr) {
  std::shared_ptr<const ReplayPlan> built;
  const ReplayPlan& plan = rec.plan ? *rec.plan : *(built = buildReplayPlan(rec));
  const Rgb* ial = attributed.albedo.data();
  const Rgb* isp = attributed.specular.data();
  const Sggx* isg = attributed.sggx.data();
  const float* icov = attributed.coverage.data();
  const int32_t* imat = attributed.material.data();
  // Only the faces named by the log are filtered (plan rows, in order of first use) with the same arithmetic as
  // applyOp; every other face keeps its input attributes (a float -> double -> float round trip is exact, so
  // this equals filtering all faces). Cost O(entries) + O(output faces).
  // Rows gathered from the faces in first-use order (spread over the mesh): each face's four columns requested
  // kAhead rows ahead. Every row is written before it is read (no zero fill).
  const size_t nrows = plan.rowFace.size();
  LargeBuffer<double> attrBuf(nrows * kChannels);
  double* attrs = attrBuf.data();
  constexpr size_t kAhead = 8;
  for (size_t r = 0; r < nrows; ++r) {
    if (r + kAhead < nrows) {
      const uint32_t F = plan.rowFace[r + kAhead];
      __builtin_prefetch(ial + F), __builtin_prefetch(isp + F), __builtin_prefetch(isg + F), __builtin_prefetch(icov + F);
    }
    loadChannels(attributed, plan.rowFace[r], &attrs[r * kChannels]);
  }
  for (size_t i = 0; i < rec.ops.size(); ++i) {
    if ((i & 16383) == 16383) intr.checkpoint(float(i) / float(rec.ops.size()));
    applyOpRows(rec, rec.ops[i], plan.entryRow.data(), attrs);
  }
  const Mesh& geo = *rec.geometry;
  auto out = std::make_shared<Mesh>();
  out->shareTopology(geo);
  out->materials = attributed.materials;
  out->colorSpace = attributed.colorSpace;
  out->sourceName = attributed.sourceName;
  out->macro.share(geo.macro);  // carried unchanged: shared, not copied
  out->source.share(geo.source);
  const size_t nfo = geo.om().n_faces();
  if (plan.identity) {
    // No collapse (every output face is the input face of the same index, as on the sub-resolution-only levels
    // of a tree): the output's attributes are the input's, so its columns share them (copy-on-write, no copy).
    out->albedo.share(attributed.albedo), out->specular.share(attributed.specular), out->sggx.share(attributed.sggx);
    out->coverage.share(attributed.coverage), out->material.share(attributed.material);
  } else {
    // The columns are appended to (reserve, then whole runs copied / filtered rows pushed): no zero-fill before
    // the writes.
    auto& oal = out->albedo.values();
    auto& osp = out->specular.values();
    auto& osg = out->sggx.values();
    auto& ocov = out->coverage.values();
    auto& omat = out->material.values();
    oal.reserve(nfo), osp.reserve(nfo), osg.reserve(nfo), ocov.reserve(nfo), omat.reserve(nfo);
    for (const ReplayPlan::Segment& s : plan.segments) {
      const uint32_t F = s.in;
      if (s.len > 0) {
        oal.insert(oal.end(), ial + F, ial + F + s.len), osp.insert(osp.end(), isp + F, isp + F + s.len);
        osg.insert(osg.end(), isg + F, isg + F + s.len), ocov.insert(ocov.end(), icov + F, icov + F + s.len);
        omat.insert(omat.end(), imat + F, imat + F + s.len);
        continue;
      }
      const double* d = &attrs[size_t(s.row) * kChannels];
      oal.push_back({float(d[0]), float(d[1]), float(d[2])});
      osp.push_back({float(d[3]), float(d[4]), float(d[5])});
      ocov.push_back(float(d[6]));
      osg.push_back({float(d[7]), float(d[8]), float(d[9]), float(d[10]), float(d[11]), float(d[12])});
      omat.push_back(imat[F]);
    }
    if (oal.size() != nfo) throw ComputeError("PrefilterReplay: replay plan does not cover the output faces");
  }
  if (ownUVs) {
    const TriMesh& iom = attributed.om();
    const OpenMesh::Vec2f* itc = iom.htexcoords2D();
    const bool canonical = out->connectivityIsCanonical();
    TriMesh& om = out->editOm();  // copies the shared topology (the UVs change, the connectivity does not)
    OpenMesh::Vec2f* otc = om.property(om.halfedge_texcoords2D_pph()).data_vector().data();
    for (size_t f = 0; f < nfo; ++f) {
      HH oh = om.halfedge_handle(FH(int(f)));
      HH ih = iom.halfedge_handle(FH(int(rec.outFaceSource[f])));  // corner k from corner k
      for (int k = 0; k < 3; ++k) {
        otc[oh.idx()] = itc[ih.idx()];
        oh = om.next_halfedge_handle(oh), ih = iom.next_halfedge_handle(ih);
      }
    }
    if (canonical) out->markConnectivityCanonical();
  }
  return out;
}
}  // namespace

std::shared_ptr<Mesh> replayPrefilter(const CollapseRecord& rec, const Mesh& attributed, Interrupter& intr) {
  checkReplayInput(rec, attributed);
  const TopologyHashes th = attributed.topologyHashes();  // memoized on the (shared) topology
  if (!(th.geometry == rec.inGeometry))
    throw InputError("PrefilterReplay: input mesh geometry (positions/faces) differs from the simplified mesh's",
                     attributed.sourceName);
  return replayUnchecked(rec, attributed, !(th.uv == rec.inUv), intr);
}

std::shared_ptr<Mesh> replayPrefilterOnInput(const CollapseRecord& rec, const Mesh& simplifiedInput, Interrupter& intr) {
  checkReplayInput(rec, simplifiedInput);
  return replayUnchecked(rec, simplifiedInput, false, intr);  // rec.geometry already has its corner UVs
}

}  // namespace simplify
}  // namespace lodgraph
