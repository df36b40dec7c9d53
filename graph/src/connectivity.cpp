// TriConnectivityBuilder: OpenMesh 9's PolyConnectivity::add_face (triangles, no prev-halfedge attribute) on plain
// arrays, see lodgraph/data/connectivity.hpp.
#include "lodgraph/data/connectivity.hpp"

#include <cstring>
#include <type_traits>
#include <utility>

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
