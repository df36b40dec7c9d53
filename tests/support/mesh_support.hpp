// Mesh helpers for tests: a mesh's serialized bytes, a grid-with-holes generator, and the oracle for
// lodgraph::TriConnectivityBuilder (lodgraph/data/connectivity.hpp): OpenMesh's own add_face.
#pragma once
#include <array>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lodgraph/bytes.hpp"
#include "lodgraph/data/mesh.hpp"

namespace lodgraph::test {

// serializeMesh's bytes (what the cache stores): equal bytes = equal meshes, corners, UVs and attributes.
inline std::string meshBytes(const Mesh& m) {
  ByteWriter w;
  serializeMesh(m, w);
  return w.take();
}

// The triangles of an n x n grid of quads on (n+1)^2 row-major vertices, two per quad, without the quads inside
// the disc (ci, cj, squared radius r2) and the quad (pi, pj): a surface with boundaries and holes.
inline std::vector<std::array<int, 3>> gridTrianglesWithHoles(int n, int ci, int cj, int r2, int pi, int pj) {
  std::vector<std::array<int, 3>> tris;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if ((i - ci) * (i - ci) + (j - cj) * (j - cj) < r2 || (i == pi && j == pj)) continue;
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      tris.push_back({a, b, d}), tris.push_back({a, d, c});
    }
  return tris;
}

// The vertex-connected components of `om` (through shared face corners): a representative vertex per vertex
// (union-find over the face corners; isolated vertices represent themselves).
inline std::vector<int> vertexComponents(const TriMesh& om) {
  std::vector<int> par(om.n_vertices());
  for (size_t i = 0; i < par.size(); ++i) par[i] = int(i);
  auto find = [&](int x) {
    while (par[size_t(x)] != x) x = par[size_t(x)] = par[size_t(par[size_t(x)])];
    return x;
  };
  for (auto f : om.faces()) {
    int a = -1;
    for (auto v : om.fv_range(f)) {
      const int r = find(v.idx());
      if (a < 0) a = r;
      else par[size_t(r)] = find(a);
    }
  }
  for (size_t i = 0; i < par.size(); ++i) par[i] = find(int(i));
  return par;
}

// What deserializeMesh and the Simplifier's output must reproduce: the vertices of `src`, then OpenMesh's
// add_face(c2, c0, c1) for every face of `src` in order (c0, c1, c2 its corners from its halfedge), each face's
// halfedge then set to the one pointing to c0, and the corner UVs copied.
inline TriMesh addFaceReference(const TriMesh& src) {
  TriMesh om;
  for (auto v : src.vertices()) om.add_vertex(src.point(v));
  for (auto f : src.faces()) {
    TriMesh::VertexHandle c[3];
    OpenMesh::Vec2f uv[3];
    auto h = src.halfedge_handle(f);
    for (int k = 0; k < 3; ++k, h = src.next_halfedge_handle(h)) c[k] = src.to_vertex_handle(h), uv[k] = src.texcoord2D(h);
    const auto nf = om.add_face(c[2], c[0], c[1]);
    if (!nf.is_valid()) continue;  // the caller compares face counts
    auto g = om.halfedge_handle(nf);
    while (om.to_vertex_handle(g) != c[0]) g = om.next_halfedge_handle(g);
    om.set_halfedge_handle(nf, g);
    for (int k = 0; k < 3; ++k, g = om.next_halfedge_handle(g)) om.set_texcoord2D(g, uv[k]);
  }
  return om;
}

// Element counts, every halfedge's to-vertex / next / prev / face (and UV, bitwise: boundary halfedges have
// none), every vertex's and face's halfedge, the points: equal.
inline ::testing::AssertionResult sameConnectivity(const TriMesh& a, const TriMesh& b) {
  if (a.n_vertices() != b.n_vertices() || a.n_edges() != b.n_edges() || a.n_faces() != b.n_faces())
    return ::testing::AssertionFailure() << "counts (v, e, f) " << a.n_vertices() << ", " << a.n_edges() << ", "
                                         << a.n_faces() << " vs " << b.n_vertices() << ", " << b.n_edges() << ", "
                                         << b.n_faces();
  for (size_t i = 0; i < a.n_halfedges(); ++i) {
    const TriMesh::HalfedgeHandle h{int(i)};
    if (a.to_vertex_handle(h) != b.to_vertex_handle(h) || a.next_halfedge_handle(h) != b.next_halfedge_handle(h) ||
        a.prev_halfedge_handle(h) != b.prev_halfedge_handle(h) || a.face_handle(h) != b.face_handle(h) ||
        (a.face_handle(h).is_valid() && std::memcmp(a.texcoord2D(h).data(), b.texcoord2D(h).data(), 8) != 0))
      return ::testing::AssertionFailure()
             << "halfedge " << i << ": to " << a.to_vertex_handle(h).idx() << "/" << b.to_vertex_handle(h).idx() << ", next "
             << a.next_halfedge_handle(h).idx() << "/" << b.next_halfedge_handle(h).idx() << ", prev "
             << a.prev_halfedge_handle(h).idx() << "/" << b.prev_halfedge_handle(h).idx() << ", face "
             << a.face_handle(h).idx() << "/" << b.face_handle(h).idx() << ", uv " << a.texcoord2D(h) << "/"
             << b.texcoord2D(h);
  }
  for (size_t v = 0; v < a.n_vertices(); ++v) {
    const TriMesh::VertexHandle vh{int(v)};
    if (a.halfedge_handle(vh) != b.halfedge_handle(vh) || a.point(vh) != b.point(vh))
      return ::testing::AssertionFailure() << "vertex " << v;
  }
  for (size_t f = 0; f < a.n_faces(); ++f)
    if (a.halfedge_handle(TriMesh::FaceHandle{int(f)}) != b.halfedge_handle(TriMesh::FaceHandle{int(f)}))
      return ::testing::AssertionFailure() << "face " << f;
  return ::testing::AssertionSuccess();
}

}  // namespace lodgraph::test
