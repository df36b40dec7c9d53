// TriConnectivityBuilder: OpenMesh 9's PolyConnectivity::add_face (triangles, no prev-halfedge attribute) on plain
// arrays, see lodgraph/data/connectivity.hpp.
#include "lodgraph/data/connectivity.hpp"

#include <algorithm>
#include <climits>
#include <cstring>
#include <type_traits>
#include <utility>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace lodgraph {

using VH = TriMesh::VertexHandle;
using FH = TriMesh::FaceHandle;
using HH = TriMesh::HalfedgeHandle;

TriConnectivityBuilder::TriConnectivityBuilder(size_t nv, size_t nf) : vHe_(nv, -1) {
  fHe_.reserve(nf);
  he_.reserve(2 * (nf + nv + 16));  // Euler bound on the edges
}

bool TriConnectivityBuilder::addFace(int32_t a, int32_t b, int32_t c, int32_t* heOut) {
  const int32_t nv = int32_t(vHe_.size());
  if (a < 0 || b < 0 || c < 0 || a >= nv || b >= nv || c >= nv || a == b || b == c || a == c) return false;
  const int32_t vh[3] = {a, b, c};
  int32_t he[3];
  bool isNew[3], adjust[3] = {false, false, false};
  for (int i = 0; i < 3; ++i) {
    const int ii = i == 2 ? 0 : i + 1;
    if (!boundaryVertex(vh[i])) return false;
    he[i] = find(vh[i], vh[ii]);
    isNew[i] = he[i] < 0;
    if (!isNew[i] && he_[he[i]].face >= 0) return false;
  }
  // The next/prev links to set (next[cacheA[i]] = cacheB[i]), applied at the end; at most 9. Left uninitialized (a
  // value-initialized std::pair array was a 144-byte rep stos per face, a fifth of this function's time).
  int32_t cacheA[18], cacheB[18];
  int nc = 0;
  auto link = [&](int32_t from, int32_t to) { cacheA[nc] = from, cacheB[nc] = to, ++nc; };
  for (int i = 0; i < 3; ++i) {  // re-link patches if necessary
    const int ii = i == 2 ? 0 : i + 1;
    if (isNew[i] || isNew[ii]) continue;
    const int32_t ip = he[i], in = he[ii];
    if (he_[ip].next == in) continue;
    const int32_t op = in ^ 1;
    int32_t bp = op;
    do bp = he_[bp].next ^ 1;
    while (he_[bp].face >= 0);
    const int32_t bn = he_[bp].next;
    if (bp == ip) return false;
    const int32_t ps = he_[ip].next, pe = he_[in].prev;
    link(bp, ps), link(pe, bn), link(ip, in);
  }
  for (int i = 0; i < 3; ++i) {  // new_edge(vh[i], vh[ii])
    if (!isNew[i]) continue;
    const int ii = i == 2 ? 0 : i + 1;
    he[i] = int32_t(he_.size());
    he_.push_back({-1, vh[ii], -1, -1}), he_.push_back({-1, vh[i], -1, -1});
  }
  const int32_t fh = int32_t(fHe_.size());
  fHe_.push_back(he[0]);  // add_face sets he[2]; the caller then makes the halfedge pointing to c0 (he[0]) first
  for (int i = 0; i < 3; ++i) {
    const int ii = i == 2 ? 0 : i + 1;
    const int32_t v = vh[ii], ip = he[i], in = he[ii];
    const int id = (isNew[i] ? 1 : 0) | (isNew[ii] ? 2 : 0);
    if (id) {
      const int32_t op = in ^ 1, on = ip ^ 1;
      if (id == 1) {
        link(he_[in].prev, on);
        vHe_[v] = on;
      } else if (id == 2) {
        link(op, he_[ip].next);
        vHe_[v] = he_[ip].next;
      } else if (vHe_[v] < 0) {
        vHe_[v] = on;
        link(op, on);
      } else {
        const int32_t bn = vHe_[v], bp = he_[bn].prev;
        link(bp, on), link(op, bn);
      }
      link(ip, in);
    } else {
      adjust[ii] = vHe_[v] == in;
    }
    he_[he[i]].face = fh;
  }
  for (int i = 0; i < nc; ++i) he_[cacheA[i]].next = cacheB[i], he_[cacheB[i]].prev = cacheA[i];
  for (int i = 0; i < 3; ++i) {
    if (!adjust[i]) continue;
    const int32_t start = vHe_[vh[i]];  // adjust_outgoing_halfedge: first boundary halfedge, clockwise
    for (int32_t h = start; h >= 0;) {
      if (he_[h].face < 0) {
        vHe_[vh[i]] = h;
        break;
      }
      h = he_[h ^ 1].next;
      if (h == start) break;
    }
  }
  if (heOut) heOut[0] = he[0], heOut[1] = he[1], heOut[2] = he[2];
  return true;
}

namespace {
// True if OpenMesh's kernel stores vertices, halfedges (in pairs per edge) and faces as plain int records (vertex:
// its halfedge; halfedge: face, to-vertex, next, prev; face: its halfedge), contiguously: checked once on a kernel
// built through the API, so a different OpenMesh layout falls back to the per-element setters.
bool kernelLayoutMatches() {
  static const bool ok = [] {
    using Edge = std::remove_reference_t<decltype(std::declval<TriMesh&>().edge(TriMesh::EdgeHandle(0)))>;
    using Vertex = std::remove_reference_t<decltype(std::declval<TriMesh&>().vertex(VH(0)))>;
    using Face = std::remove_reference_t<decltype(std::declval<TriMesh&>().face(FH(0)))>;
    if (sizeof(Edge) != 32 || sizeof(Vertex) != 4 || sizeof(Face) != 4) return false;
    TriMesh m;
    VH v[4];
    for (auto& x : v) x = m.add_vertex(TriMesh::Point(0, 0, 0));
    m.add_face(v[0], v[1], v[2]), m.add_face(v[0], v[2], v[3]);
    const char* he = reinterpret_cast<const char*>(&m.edge(TriMesh::EdgeHandle(0)));
    for (size_t h = 0; h < m.n_halfedges(); ++h) {
      const HH hh{int(h)};
      int32_t raw[4];
      std::memcpy(raw, he + 16 * h, 16);
      if (raw[0] != m.face_handle(hh).idx() || raw[1] != m.to_vertex_handle(hh).idx() ||
          raw[2] != m.next_halfedge_handle(hh).idx() || raw[3] != m.prev_halfedge_handle(hh).idx())
        return false;
    }
    for (size_t i = 0; i < m.n_vertices(); ++i) {
      int32_t raw;
      std::memcpy(&raw, reinterpret_cast<const char*>(&m.vertex(VH(0))) + 4 * i, 4);
      if (raw != m.halfedge_handle(VH(int(i))).idx()) return false;
    }
    for (size_t i = 0; i < m.n_faces(); ++i) {
      int32_t raw;
      std::memcpy(&raw, reinterpret_cast<const char*>(&m.face(FH(0))) + 4 * i, 4);
      if (raw != m.halfedge_handle(FH(int(i))).idx()) return false;
    }
    return true;
  }();
  return ok;
}
}  // namespace

bool TriConnectivityBuilder::beginCopy(const TriMesh& src) {
  KernelView kv;
  if (!kernelView(src, kv)) return false;
  srcVertices_ = src.n_vertices(), srcEdges_ = src.n_edges(), srcFaces_ = src.n_faces();
  srcHe_ = reinterpret_cast<const He*>(kv.he);  // He is the record layout kernelView checked
  srcVHe_ = kv.vertexHe;
  srcFHe_ = kv.faceHe;
  srcUv_ = src.htexcoords2D();
  runs_.clear();
  return true;
}

bool TriConnectivityBuilder::copyRun(int32_t F, int32_t G) {
  if (F < 0 || G <= F || size_t(G) > srcFaces_) return false;
  // The src edges the run's faces created: their even halfedges, consecutive in a canonical src.
  // A face's three halfedges from one record: its halfedge's next and prev (a triangle), no chain of loads.
  int32_t lo = INT32_MAX, hi = -1, count = 0;
  for (int32_t g = F; g < G; ++g) {
    const int32_t h0 = srcFHe_[g];
    const int32_t hs[3] = {h0, srcHe_[h0].next, srcHe_[h0].prev};
    for (const int32_t h : hs)
      if (!(h & 1)) lo = std::min(lo, h >> 1), hi = std::max(hi, h >> 1), ++count;
  }
  if (count == 0) lo = runs_.empty() ? 0 : runs_.back().E1, hi = lo - 1;  // empty, in order
  if (hi - lo + 1 != count) return false;  // not one contiguous range: not canonical
  if (!runs_.empty() && lo < runs_.back().E1 && count) return false;
  const int32_t e = int32_t(he_.size() / 2), f = int32_t(fHe_.size());
  runs_.push_back({F, G, f, lo, hi + 1, e});
  he_.resize(he_.size() + 2 * size_t(count));  // filled by finishCopy
  fHe_.resize(fHe_.size() + size_t(G - F));
  return true;
}

const TriConnectivityBuilder::Run* TriConnectivityBuilder::runOf(int32_t e) const {
  auto it = std::upper_bound(runs_.begin(), runs_.end(), e, [](int32_t x, const Run& r) { return x < r.E1; });
  return it == runs_.end() || e < it->E0 ? nullptr : &*it;
}

int32_t TriConnectivityBuilder::mapHe(int32_t h) const {
  const Run* r = h < 0 ? nullptr : runOf(h >> 1);
  return r ? h + 2 * (r->e - r->E0) : -1;
}

bool TriConnectivityBuilder::finishCopy(const int32_t* vertexMap, const int32_t* faceMap, const uint8_t* rebuilt,
                                        OpenMesh::Vec2f* uv) {
  bool ok = true;
  for (const Run& r : runs_) {
    // Within the run every reference is shifted by the run's offsets; a reference outside it (the component has
    // faces in other runs) is looked up, off the common path (unsigned range tests, one rarely taken branch).
    const int32_t h0 = 2 * r.E0, h1 = 2 * r.E1, dh = 2 * (r.e - r.E0), df = r.f - r.F;
    const uint32_t nh = uint32_t(h1 - h0), nfr = uint32_t(r.G - r.F);
    const He* src = srcHe_ + h0;
    He* out = he_.data() + (h0 + dh);
    const OpenMesh::Vec2f* suv = srcUv_ + h0;
    OpenMesh::Vec2f* ouv = uv + (h0 + dh);
    // A record outside the common case (a reference out of the run): looked up, off the fast path.
    auto slow = [&](const He& s, He& o) {
      if (s.face >= 0 && uint32_t(s.face - r.F) >= nfr) o.face = faceMap[s.face];
      if (uint32_t(s.next - h0) >= nh) o.next = mapHe(s.next);
      if (uint32_t(s.prev - h0) >= nh) o.prev = mapHe(s.prev);
      ok &= (o.next | o.prev) >= 0 && (s.face < 0 || o.face >= 0);
    };
    uint32_t i = 0;
    int32_t toBits = 0;  // OR of the mapped to-vertices: negative if one was removed
#if defined(__SSE2__)
    // SSE2: a record is one vector (face, to, next, prev), shifted by (df, -, dh, dh); a boundary face (-1) stays -1
    // (OR with the all-ones lane) and the to-vertex is looked up and stored over the shifted one. The range tests
    // (signed compares of the offsets with the sign bit flipped: unsigned x - lo < n) are tested per pair of
    // records; a reference out of the run is looked up (slow, rarely taken). UVs two at a time, (0, 0) on boundary
    // halfedges. The rest of Simplify on oak_medium (output mesh, maps, plan): 0.42 -> 0.365 ms against the scalar
    // loop (the tail below).
    {
      const __m128i sign = _mm_set1_epi32(INT32_MIN), zero = _mm_setzero_si128();
      const __m128i base = _mm_setr_epi32(r.F, 0, h0, h0);
      const __m128i lim = _mm_xor_si128(_mm_setr_epi32(int32_t(nfr), 0, int32_t(nh), int32_t(nh)), sign);
      const __m128i add = _mm_setr_epi32(df, 0, dh, dh);
      const __m128i lane0 = _mm_setr_epi32(-1, 0, 0, 0), tested = _mm_setr_epi32(-1, 0, -1, -1);
      int32_t bits = 0;
      for (; i + 2 <= nh; i += 2) {
        const __m128i s0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i));
        const __m128i s1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i + 1));
        const __m128i n0 = _mm_cmplt_epi32(s0, zero), n1 = _mm_cmplt_epi32(s1, zero);  // lane 0: face < 0
        const __m128i f0 = _mm_and_si128(n0, lane0), f1 = _mm_and_si128(n1, lane0);
        const __m128i in0 = _mm_or_si128(_mm_cmplt_epi32(_mm_xor_si128(_mm_sub_epi32(s0, base), sign), lim), f0);
        const __m128i in1 = _mm_or_si128(_mm_cmplt_epi32(_mm_xor_si128(_mm_sub_epi32(s1, base), sign), lim), f1);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), _mm_or_si128(_mm_add_epi32(s0, add), f0));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i + 1), _mm_or_si128(_mm_add_epi32(s1, add), f1));
        const int32_t t0 = vertexMap[src[i].to], t1 = vertexMap[src[i + 1].to];
        out[i].to = t0, out[i + 1].to = t1, bits |= t0 | t1;
        if (__builtin_expect(_mm_movemask_epi8(_mm_andnot_si128(_mm_and_si128(in0, in1), tested)) != 0, 0))
          slow(src[i], out[i]), slow(src[i + 1], out[i + 1]);
        // Lane 0 of each face mask spread to its UV's 64 bits: (n0[0], n0[0], n1[0], n1[0]).
        const __m128i m = _mm_unpacklo_epi64(_mm_shuffle_epi32(n0, 0), _mm_shuffle_epi32(n1, 0));
        const __m128i uv2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(suv + i));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(ouv + i), _mm_andnot_si128(m, uv2));
      }
      toBits |= bits;
    }
#endif
    for (; i < nh; ++i) {
      const He s = src[i];
      He o{s.face < 0 ? -1 : s.face + df, vertexMap[s.to], s.next + dh, s.prev + dh};
      if (__builtin_expect(!((uint32_t(s.face - r.F) < nfr || s.face < 0) && uint32_t(s.next - h0) < nh &&
                             uint32_t(s.prev - h0) < nh), 0))
        slow(s, o);
      toBits |= o.to;
      out[i] = o;
      ouv[i] = s.face < 0 ? OpenMesh::Vec2f(0.f, 0.f) : suv[i];
    }
    ok &= toBits >= 0;
    for (int32_t g = r.F; g < r.G; ++g) {
      const int32_t h = srcFHe_[g];
      ok &= (fHe_[size_t(g + df)] = h >= h0 && h < h1 ? h + dh : mapHe(h)) >= 0;
    }
  }
  if (!ok) return false;
  const Run* last = nullptr;  // vertices mostly follow their run's order: try the last one first
  for (size_t v = 0; v < srcVertices_; ++v) {
    if (rebuilt[v] || vertexMap[v] < 0) continue;
    const int32_t h = srcVHe_[v];
    if (h < 0) continue;  // isolated
    if (!last || h < 2 * last->E0 || h >= 2 * last->E1)
      if (!(last = runOf(h >> 1))) return false;
    vHe_[size_t(vertexMap[v])] = h + 2 * (last->e - last->E0);
  }
  return true;
}

bool TriConnectivityBuilder::kernelView(const TriMesh& om, KernelView& out) {
  if (!kernelLayoutMatches()) return false;
  out.he = om.n_edges() ? reinterpret_cast<const int32_t*>(&om.edge(TriMesh::EdgeHandle(0))) : nullptr;
  out.faceHe = om.n_faces() ? reinterpret_cast<const int32_t*>(&om.face(FH(0))) : nullptr;
  out.vertexHe = om.n_vertices() ? reinterpret_cast<const int32_t*>(&om.vertex(VH(0))) : nullptr;
  return true;
}

bool TriConnectivityBuilder::markConnected(const TriMesh& om, uint8_t* mark, size_t limit) {
  KernelView kv;
  if (!kernelView(om, kv)) return false;
  const size_t nv = om.n_vertices();
  if (!nv || !om.n_edges()) return true;
  const He* he = reinterpret_cast<const He*>(kv.he);
  const int32_t* vhe = kv.vertexHe;
  // 1: a seed not walked yet; 2: walked or queued (so each vertex is walked once); set to 1 at the end.
  std::vector<int32_t> stack;
  size_t marked = 0;
  for (size_t v0 = 0; v0 < nv; ++v0) {
    if (mark[v0] != 1) continue;
    mark[v0] = 2, stack.push_back(int32_t(v0));
    if (++marked > limit) return false;
    while (!stack.empty()) {
      const int32_t start = vhe[stack.back()];
      stack.pop_back();
      if (start < 0) continue;
      int32_t h = start;
      do {
        const int32_t w = he[h].to;
        if (mark[w] != 2) {
          if (++marked > limit) return false;
          mark[w] = 2, stack.push_back(w);
        }
        h = he[h ^ 1].next;  // clockwise: the next outgoing halfedge
      } while (h != start);
    }
  }
  for (size_t v = 0; v < nv; ++v) mark[v] = mark[v] != 0;
  return true;
}

void TriConnectivityBuilder::writeTo(TriMesh& om) const {
  om.resize(vHe_.size(), he_.size() / 2, fHe_.size());
  if (kernelLayoutMatches()) {  // the kernel's records are he_'s, vHe_'s and fHe_'s: one copy per array
    if (!he_.empty()) std::memcpy(&om.edge(TriMesh::EdgeHandle(0)), he_.data(), he_.size() * sizeof(He));
    if (!vHe_.empty()) std::memcpy(&om.vertex(VH(0)), vHe_.data(), vHe_.size() * 4);
    if (!fHe_.empty()) std::memcpy(&om.face(FH(0)), fHe_.data(), fHe_.size() * 4);
    return;
  }
  for (size_t v = 0; v < vHe_.size(); ++v) om.set_halfedge_handle(VH(int(v)), HH(vHe_[v]));
  for (size_t h = 0; h < he_.size(); ++h) {
    const HH hh{int(h)};
    om.set_vertex_handle(hh, VH(he_[h].to));
    om.set_next_halfedge_handle(hh, HH(he_[h].next));
    om.set_face_handle(hh, FH(he_[h].face));
  }
  for (size_t f = 0; f < fHe_.size(); ++f) om.set_halfedge_handle(FH(int(f)), HH(fHe_[f]));
}

}  // namespace lodgraph
