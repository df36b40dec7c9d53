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
  const size_t nh = 2 * (nf + nv + 16);  // Euler bound on the edges
  to_.reserve(nh), next_.reserve(nh), prev_.reserve(nh), face_.reserve(nh);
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
    if (!isNew[i] && face_[he[i]] >= 0) return false;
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
    if (next_[ip] == in) continue;
    const int32_t op = in ^ 1;
    int32_t bp = op;
    do bp = next_[bp] ^ 1;
    while (face_[bp] >= 0);
    const int32_t bn = next_[bp];
    if (bp == ip) return false;
    const int32_t ps = next_[ip], pe = prev_[in];
    link(bp, ps), link(pe, bn), link(ip, in);
  }
  for (int i = 0; i < 3; ++i) {  // new_edge(vh[i], vh[ii])
    if (!isNew[i]) continue;
    const int ii = i == 2 ? 0 : i + 1;
    he[i] = int32_t(to_.size());
    to_.push_back(vh[ii]), to_.push_back(vh[i]);
    for (int k = 0; k < 2; ++k) next_.push_back(-1), prev_.push_back(-1), face_.push_back(-1);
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
        link(prev_[in], on);
        vHe_[v] = on;
      } else if (id == 2) {
        link(op, next_[ip]);
        vHe_[v] = next_[ip];
      } else if (vHe_[v] < 0) {
        vHe_[v] = on;
        link(op, on);
      } else {
        const int32_t bn = vHe_[v], bp = prev_[bn];
        link(bp, on), link(op, bn);
      }
      link(ip, in);
    } else {
      adjust[ii] = vHe_[v] == in;
    }
    face_[he[i]] = fh;
  }
  for (int i = 0; i < nc; ++i) next_[cacheA[i]] = cacheB[i], prev_[cacheB[i]] = cacheA[i];
  for (int i = 0; i < 3; ++i) {
    if (!adjust[i]) continue;
    const int32_t start = vHe_[vh[i]];  // adjust_outgoing_halfedge: first boundary halfedge, clockwise
    for (int32_t h = start; h >= 0;) {
      if (face_[h] < 0) {
        vHe_[vh[i]] = h;
        break;
      }
      h = next_[h ^ 1];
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
  om.resize(vHe_.size(), to_.size() / 2, fHe_.size());
  if (kernelLayoutMatches()) {
    // One sequential pass per array into the kernel's storage (the setters cost a handle check and, for next, a
    // scattered write of the next halfedge's prev: prev_ already holds it).
    if (!to_.empty()) {
      int32_t* d = reinterpret_cast<int32_t*>(&om.edge(TriMesh::EdgeHandle(0)));
      for (size_t h = 0, n = to_.size(); h < n; ++h, d += 4) d[0] = face_[h], d[1] = to_[h], d[2] = next_[h], d[3] = prev_[h];
    }
    if (!vHe_.empty()) std::memcpy(&om.vertex(VH(0)), vHe_.data(), vHe_.size() * 4);
    if (!fHe_.empty()) std::memcpy(&om.face(FH(0)), fHe_.data(), fHe_.size() * 4);
    return;
  }
  for (size_t v = 0; v < vHe_.size(); ++v) om.set_halfedge_handle(VH(int(v)), HH(vHe_[v]));
  for (size_t h = 0; h < to_.size(); ++h) {
    const HH hh{int(h)};
    om.set_vertex_handle(hh, VH(to_[h]));
    om.set_next_halfedge_handle(hh, HH(next_[h]));
    om.set_face_handle(hh, FH(face_[h]));
  }
  for (size_t f = 0; f < fHe_.size(); ++f) om.set_halfedge_handle(FH(int(f)), HH(fHe_[f]));
}

// find_halfedge: clockwise around a from its halfedge.
int32_t TriConnectivityBuilder::find(int32_t a, int32_t b) const {
  const int32_t start = vHe_[a];
  for (int32_t h = start; h >= 0;) {
    if (to_[h] == b) return h;
    h = next_[h ^ 1];
    if (h == start) break;
  }
  return -1;
}

}  // namespace lodgraph
