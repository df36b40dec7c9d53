#pragma once
// Bulk construction of a TriMesh's connectivity: the exact result of a sequence of OpenMesh add_face calls,
// computed on plain arrays and written into the kernel at once.
//
// PolyConnectivity::add_face for triangles (OpenMesh 9, a TriMesh with DefaultTraits' prev-halfedge attribute, as
// lodgraph's MeshTraits): the same halfedges, edges (new_edge order: halfedge 2e points to the second vertex),
// next links, vertex halfedges (including adjust_outgoing_halfedge's clockwise search) and face halfedges as the
// sequence of add_face calls, without OpenMesh's per-element property resizing and circulators (add_face was ~2 us
// per face on a 280k-face mesh; this is a fraction of that). prev is kept in each halfedge record, as the kernel
// stores it. Used by deserializeMesh (every mesh loaded from the cache) and by the Simplifier's
// output; checked against add_face byte for byte by tests/unit/test_data.cpp (ConnectivityBuilderEqualsAddFace)
// and tests/unit/test_simplify.cpp (OutputConnectivityEqualsAddFace).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lodgraph/data/mesh.hpp"

namespace lodgraph {

class TriConnectivityBuilder {
 public:
  // nv vertices (ids 0..nv-1), room for nf faces (a hint: more may be added).
  TriConnectivityBuilder(size_t nv, size_t nf);
  // add_face(a, b, c). false: add_face would have refused the face (complex vertex or edge, failed patch
  // re-linking), or the ids are out of range or not distinct; nothing is changed then. `he`, if given, receives
  // the face's halfedges: he[0] points to b (the face's halfedge), he[1] to c, he[2] to a.
  bool addFace(int32_t a, int32_t b, int32_t c, int32_t* he = nullptr);
  size_t faceCount() const { return fHe_.size(); }
  size_t halfedgeCount() const { return he_.size(); }
  // The halfedge of face f: the one pointing to the face's second vertex (b of addFace(a, b, c)), so the
  // face's corners from its halfedge are b, c, a.
  int32_t faceHalfedge(size_t f) const { return fHe_[f]; }
  int32_t nextHalfedge(int32_t h) const { return he_[size_t(h)].next; }

  // Copying the unchanged components of a canonical source (Mesh::connectivityIsCanonical). The records of a
  // vertex-connected component depend on its own faces alone, in order; so where a rebuild of `src` (faces in
  // src's order, some removed or changed) leaves a component's faces all in place, unchanged, their records are
  // src's, renumbered: each edge a face created in src (its even halfedge is that face's) it creates again, in the
  // same order. A run of consecutive src faces of such components creates a contiguous range of src edges, which
  // becomes a contiguous range of output edges: its records are copied in bulk, shifted.
  // beginCopy(src) once (false: OpenMesh's kernel does not store plain records, copy nothing then); then, in the
  // face sequence, copyRun(F, G) in place of the addFace calls of src faces [F, G) (all of unchanged components),
  // addFace for the others (the components are disjoint: neither reads the other's records); then finishCopy.
  // false from copyRun or finishCopy: src was not canonical or a copied component was not whole (a reference to a
  // halfedge no copied face made); the builder is then unusable (the caller rebuilds without copying).
  bool beginCopy(const TriMesh& src);
  bool copyRun(int32_t F, int32_t G);
  // Fills in the copied records and their halfedge UVs (uv: the output's per-halfedge array, at least
  // halfedgeCount() long; a copied boundary halfedge gets (0, 0)): vertexMap (src vertex -> output vertex, -1:
  // removed), faceMap (src face -> output face), rebuilt[v] != 0 for the src vertices of the components built
  // by addFace (the others' halfedges come from src).
  bool finishCopy(const int32_t* vertexMap, const int32_t* faceMap, const uint8_t* rebuilt, OpenMesh::Vec2f* uv);
  // Marks (mark[v] = 1) every vertex of `om` connected through faces to a marked one (mark[v] 0 or 1 on entry):
  // walks the one-rings (outgoing halfedges clockwise, which visits every fan of a non-manifold vertex). false
  // (mark then unspecified): more than `limit` vertices would be marked, or the kernel's layout is not the
  // plain-record one.
  static bool markConnected(const TriMesh& om, uint8_t* mark, size_t limit);
  // om's connectivity records as plain arrays, read-only: per halfedge h, he[4h .. 4h+3] = its face (-1:
  // boundary), to-vertex, next and prev halfedges (the two of an edge adjacent: h ^ 1 is the opposite); per face
  // and per vertex its halfedge (null where there are none). false (out untouched): OpenMesh's kernel does not
  // store plain records (then use its accessors). The one place the kernel's memory is reinterpreted.
  struct KernelView {
    const int32_t* he = nullptr;
    const int32_t* faceHe = nullptr;
    const int32_t* vertexHe = nullptr;
  };
  static bool kernelView(const TriMesh& om, KernelView& out);

  // Resizes om to (nv, edges, faces) and writes the connectivity (vertex, halfedge and face links). Points and
  // other properties are left as they are (existing vertices keep their points; new elements get defaults).
  void writeTo(TriMesh& om) const;

 private:
  // A halfedge as OpenMesh's ArrayKernel stores it (face, to-vertex, next, prev; the two of an edge adjacent):
  // find() reads a halfedge's target and its opposite's next from one edge record, and writeTo copies the
  // array into the kernel as it is when the layouts match.
  struct He {
    int32_t face, to, next, prev;
  };
  static_assert(sizeof(He) == 16, "one OpenMesh halfedge record");
  bool boundaryVertex(int32_t v) const { return vHe_[v] < 0 || he_[vHe_[v]].face < 0; }
  // find_halfedge(a, b): clockwise around a from its halfedge (-1: none).
  int32_t find(int32_t a, int32_t b) const {
    const int32_t start = vHe_[a];
    for (int32_t h = start; h >= 0;) {
      if (he_[h].to == b) return h;
      h = he_[h ^ 1].next;
      if (h == start) break;
    }
    return -1;
  }
  std::vector<He, LargeArrayAllocatorNoInit<He>> he_;  // copyRun's ranges are left for finishCopy to fill
  std::vector<int32_t> vHe_, fHe_;
  // Copy state: src's records and texture coordinates; the runs copied, in face order (so by src edge too).
  const He* srcHe_ = nullptr;
  const int32_t* srcVHe_ = nullptr;
  const int32_t* srcFHe_ = nullptr;
  const OpenMesh::Vec2f* srcUv_ = nullptr;
  size_t srcVertices_ = 0, srcEdges_ = 0, srcFaces_ = 0;
  struct Run {
    int32_t F, G;    // src faces [F, G) -> output faces from f
    int32_t f;
    int32_t E0, E1;  // src edges [E0, E1) -> output edges from e
    int32_t e;
  };
  std::vector<Run> runs_;
  const Run* runOf(int32_t e) const;  // the copied run that made src edge e, nullptr: none
  int32_t mapHe(int32_t h) const;     // a src halfedge of a copied run -> its output halfedge, -1: not copied
};

// Read access to a TriMesh's face walks through one interface, two ways (ids as ints): KernelRecords reads the
// kernel's records as plain arrays (TriConnectivityBuilder::kernelView), KernelAccessors goes through OpenMesh's
// accessors. faceHe(f): the face's halfedge; to(h), from(h): its to- and from-vertex; oppFace(h): the opposite
// halfedge's face (< 0: boundary); next(h), prev(h); prefetchFace(f): requests the lines of the face's first
// halfedge (a walk ahead).
struct KernelRecords {
  const int32_t* he;
  const int32_t* fhe;
  int32_t faceHe(size_t f) const { return fhe[f]; }
  int32_t to(int32_t h) const { return he[4 * h + 1]; }
  int32_t from(int32_t h) const { return he[4 * (h ^ 1) + 1]; }  // the opposite's to-vertex: the same edge record
  int32_t oppFace(int32_t h) const { return he[4 * (h ^ 1)]; }
  int32_t next(int32_t h) const { return he[4 * h + 2]; }
  int32_t prev(int32_t h) const { return he[4 * h + 3]; }
  void prefetchFace(size_t f) const { __builtin_prefetch(he + 4 * fhe[f]); }
};
struct KernelAccessors {
  const TriMesh& m;
  int32_t faceHe(size_t f) const { return m.halfedge_handle(TriMesh::FaceHandle(int(f))).idx(); }
  int32_t to(int32_t h) const { return m.to_vertex_handle(TriMesh::HalfedgeHandle(h)).idx(); }
  int32_t from(int32_t h) const { return m.from_vertex_handle(TriMesh::HalfedgeHandle(h)).idx(); }
  int32_t oppFace(int32_t h) const {
    return m.face_handle(m.opposite_halfedge_handle(TriMesh::HalfedgeHandle(h))).idx();
  }
  int32_t next(int32_t h) const { return m.next_halfedge_handle(TriMesh::HalfedgeHandle(h)).idx(); }
  int32_t prev(int32_t h) const { return m.prev_halfedge_handle(TriMesh::HalfedgeHandle(h)).idx(); }
  void prefetchFace(size_t f) const { __builtin_prefetch(&m.halfedge(TriMesh::HalfedgeHandle(faceHe(f)))); }
};
// fn(KernelRecords{...}) where the kernel stores plain records and `accessors` is false, else
// fn(KernelAccessors{om}): one walk, instantiated for each.
template <class Fn>
decltype(auto) visitKernel(const TriMesh& om, bool accessors, Fn&& fn) {
  TriConnectivityBuilder::KernelView kv;
  if (!accessors && TriConnectivityBuilder::kernelView(om, kv)) return fn(KernelRecords{kv.he, kv.faceHe});
  return fn(KernelAccessors{om});
}

}  // namespace lodgraph
