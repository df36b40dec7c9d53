#include "mesh/mesh_ops.hpp"

#include <algorithm>
#include <stdexcept>

namespace lodgraph {

namespace {

// Appends face f of src to dst (vertex map `vmap` from src vertex index to dst handle).
void appendFace(const Mesh& src, TriMesh::FaceHandle f, Mesh& dst, std::vector<TriMesh::VertexHandle>& vmap, int materialOffset) {
  TriMesh::VertexHandle v[3];
  TriMesh::HalfedgeHandle hs[3];
  int k = 0;
  for (auto h : src.om().fh_range(f)) {
    hs[k] = h;
    auto sv = src.om().to_vertex_handle(h);
    if (!vmap[sv.idx()].is_valid()) vmap[sv.idx()] = dst.editOm().add_vertex(src.om().point(sv));
    v[k++] = vmap[sv.idx()];
  }
  auto nf = dst.addTriangle(v[0], v[1], v[2]);
  if (!nf.is_valid()) {  // would create a complex edge: give this face its own vertices
    for (int i = 0; i < 3; ++i) v[i] = dst.editOm().add_vertex(dst.om().point(v[i]));
    nf = dst.addTriangle(v[0], v[1], v[2]);
    if (!nf.is_valid()) throw std::runtime_error("cannot add face");
  }
  // Per-corner UVs: match the corner that points to the same vertex.
  for (auto h : dst.om().fh_range(nf)) {
    auto dv = dst.om().to_vertex_handle(h);
    for (int i = 0; i < 3; ++i)
      if (v[i] == dv) dst.editOm().set_texcoord2D(h, src.om().texcoord2D(hs[i]));
  }
  dst.albedo[nf] = src.albedo[f];
  dst.specular[nf] = src.specular[f];
  dst.sggx[nf] = src.sggx[f];
  dst.coverage[nf] = src.coverage[f];
  int mat = src.material[f];
  dst.material[nf] = mat < 0 ? mat : mat + materialOffset;
  dst.macro[nf] = src.macro[f];
  dst.source[nf] = src.source[f];
}

void copyHeader(const Mesh& src, Mesh& dst) {
  dst.materials = src.materials;
  dst.colorSpace = src.colorSpace;
  dst.sourceName = src.sourceName;
}

}  // namespace

Mesh filterFaces(const Mesh& m, const std::function<bool(int)>& keep) {
  Mesh out;
  copyHeader(m, out);
  std::vector<int> kept;
  kept.reserve(m.om().n_faces());
  for (auto f : m.om().faces())
    if (keep(f.idx())) kept.push_back(f.idx());
  // Upper bounds (every kept face's vertices, at most 3 edges per face): no reallocation while adding.
  out.editOm().reserve(std::min(m.om().n_vertices(), 3 * kept.size()), std::min(m.om().n_edges(), 3 * kept.size()), kept.size());
  std::vector<TriMesh::VertexHandle> vmap(m.om().n_vertices());
  for (int fi : kept) appendFace(m, TriMesh::FaceHandle(fi), out, vmap, 0);
  return out;
}

namespace {
bool hasDeletedElements(const TriMesh& om) {
  for (auto v : om.all_vertices())
    if (om.status(v).deleted()) return true;
  for (auto f : om.all_faces())
    if (om.status(f).deleted()) return true;
  for (auto e : om.all_edges())
    if (om.status(e).deleted()) return true;
  return false;
}
}  // namespace

Mesh mergeMeshes(const Mesh& a, const Mesh& b) {
  if (!hasDeletedElements(a.om())) {
    // a is a valid mesh: copied as a whole (its vertices, faces, corners and attributes, in its order),
    // instead of re-adding its faces one by one; b's faces follow.
    Mesh out(a);
    if (out.colorSpace.empty()) out.colorSpace = b.colorSpace;
    out.materials.insert(out.materials.end(), b.materials.begin(), b.materials.end());
    out.editOm().reserve(a.om().n_vertices() + b.om().n_vertices(), a.om().n_edges() + b.om().n_edges(), a.om().n_faces() + b.om().n_faces());
    std::vector<TriMesh::VertexHandle> vb(b.om().n_vertices());
    for (auto f : b.om().faces()) appendFace(b, f, out, vb, int(a.materials.size()));
    return out;
  }
  Mesh out;
  copyHeader(a, out);
  if (out.colorSpace.empty()) out.colorSpace = b.colorSpace;
  out.materials.insert(out.materials.end(), b.materials.begin(), b.materials.end());
  out.editOm().reserve(a.om().n_vertices() + b.om().n_vertices(), a.om().n_edges() + b.om().n_edges(), a.om().n_faces() + b.om().n_faces());
  std::vector<TriMesh::VertexHandle> va(a.om().n_vertices()), vb(b.om().n_vertices());
  for (auto f : a.om().faces()) appendFace(a, f, out, va, 0);
  for (auto f : b.om().faces()) appendFace(b, f, out, vb, int(a.materials.size()));
  return out;
}

}  // namespace lodgraph
