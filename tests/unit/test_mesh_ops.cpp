// Face subsets and concatenation (nodes/mesh/mesh_ops.hpp): every kept face arrives in order with its
// corners (positions, orientation, per-corner UVs) and all per-face attributes, and nothing else is added.
#include <gtest/gtest.h>

#include <array>
#include <set>

#include "lodgraph/lodgraph.hpp"
#include "mesh/mesh_ops.hpp"
#include "test_support.hpp"

using namespace lodgraph;

namespace {

// n×n grid of quads, two triangles each, with distinct per-corner UVs and per-face attributes.
Mesh grid(int n, int materials, double z) {
  Mesh m;
  std::vector<TriMesh::VertexHandle> v;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) v.push_back(m.editOm().add_vertex({double(i), double(j), z + 0.01 * i * j}));
  auto at = [&](int i, int j) { return v[size_t(j * (n + 1) + i)]; };
  int k = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      for (int t = 0; t < 2; ++t) {
        auto f = t == 0 ? m.addTriangle(at(i, j), at(i + 1, j), at(i + 1, j + 1))
                        : m.addTriangle(at(i, j), at(i + 1, j + 1), at(i, j + 1));
        const int fi = f.idx();
        for (auto h : m.om().fh_range(f)) m.editOm().set_texcoord2D(h, {0.001f * float(k), 0.5f - 0.002f * float(k++)});
        m.albedo[f] = {0.01f * fi, 0.5f, 1.f - 0.01f * fi};
        m.specular[f] = {0.f, 0.001f * fi, 0.f};
        m.sggx[f] = {1.f, 2.f, 3.f, 0.001f * fi, 0.f, -0.001f * fi};
        m.coverage[f] = float(fi % 5) / 4.f;
        m.material[f] = materials ? fi % materials : -1;
        m.macro[f] = uint8_t(fi % 3 == 0);
        m.source[f] = 5000 + fi;
      }
  m.materials.resize(size_t(materials));
  for (int i = 0; i < materials; ++i) m.materials[size_t(i)].name = "m" + std::to_string(i);
  return m;
}

struct Corners {
  std::array<OpenMesh::Vec3d, 3> p;
  std::array<OpenMesh::Vec2f, 3> uv;
};
Corners corners(const Mesh& m, TriMesh::FaceHandle f) {
  Corners c;
  int k = 0;
  for (auto h : m.om().fh_range(f)) {
    c.p[size_t(k)] = m.om().point(m.om().to_vertex_handle(h));
    c.uv[size_t(k++)] = m.om().texcoord2D(h);
  }
  return c;
}

// Face g of `out` is face f of `src`: same corners in the same cyclic order (any rotation), same
// per-corner UVs, same attributes (material shifted by materialOffset).
void expectSameFace(const Mesh& src, TriMesh::FaceHandle f, const Mesh& out, TriMesh::FaceHandle g, int materialOffset) {
  const Corners a = corners(src, f), b = corners(out, g);
  int rot = -1;
  for (int r = 0; r < 3 && rot < 0; ++r)
    if (a.p[0] == b.p[size_t(r)] && a.p[1] == b.p[size_t((r + 1) % 3)] && a.p[2] == b.p[size_t((r + 2) % 3)]) rot = r;
  ASSERT_GE(rot, 0) << "face " << g.idx() << " is not face " << f.idx() << " with the same orientation";
  for (int c = 0; c < 3; ++c) EXPECT_EQ(a.uv[size_t(c)], b.uv[size_t((rot + c) % 3)]) << "corner " << c << " of face " << g.idx();
  EXPECT_EQ(src.albedo[f], out.albedo[g]);
  EXPECT_EQ(src.specular[f], out.specular[g]);
  EXPECT_EQ(src.sggx[f], out.sggx[g]);
  EXPECT_EQ(src.coverage[f], out.coverage[g]);
  const int mat = src.material[f];
  EXPECT_EQ(mat < 0 ? mat : mat + materialOffset, out.material[g]);
  EXPECT_EQ(src.macro[f], out.macro[g]);
  EXPECT_EQ(src.source[f], out.source[g]);
}

size_t usedVertices(const Mesh& m) {
  std::set<int> used;
  for (auto f : m.om().faces())
    for (auto v : m.om().fv_range(f)) used.insert(v.idx());
  return used.size();
}

}  // namespace

TEST(MeshOps, FilterKeepsExactlyTheSelectedFacesInOrder) {
  const Mesh m = grid(12, 3, 0.0);
  // A checkerboard of quads: kept regions touch at single vertices (non-manifold vertices for OpenMesh).
  auto keep = [&](int f) { return ((f / 2) % 12 + (f / 2) / 12) % 2 == 0 || f % 7 == 0; };
  const Mesh out = filterFaces(m, keep);
  std::vector<int> kept;
  for (auto f : m.om().faces())
    if (keep(f.idx())) kept.push_back(f.idx());
  ASSERT_EQ(out.faceCount(), kept.size());
  for (size_t i = 0; i < kept.size(); ++i)
    expectSameFace(m, TriMesh::FaceHandle(kept[i]), out, TriMesh::FaceHandle(int(i)), 0);
  // No unused vertices; at most the distinct source vertices of the kept faces plus 3 per split face.
  EXPECT_EQ(usedVertices(out), out.vertexCount());
  std::set<int> srcUsed;
  for (int f : kept)
    for (auto v : m.om().fv_range(TriMesh::FaceHandle(f))) srcUsed.insert(v.idx());
  EXPECT_GE(out.vertexCount(), srcUsed.size());
  EXPECT_LE(out.vertexCount(), srcUsed.size() + 3 * kept.size());
  EXPECT_EQ(out.materials, m.materials);
  // Deterministic and valid for the serializer (no deleted elements): same bytes twice.
  ByteWriter w1, w2;
  serializeMesh(out, w1);
  serializeMesh(filterFaces(m, keep), w2);
  EXPECT_TRUE(w1.bytes() == w2.bytes());
  // Keeping nothing / everything.
  EXPECT_EQ(filterFaces(m, [](int) { return false; }).faceCount(), 0u);
  const Mesh all = filterFaces(m, [](int) { return true; });
  EXPECT_EQ(all.faceCount(), m.faceCount());
  EXPECT_EQ(all.vertexCount(), m.vertexCount());
}

TEST(MeshOps, MergeIsAThenBWithShiftedMaterials) {
  const Mesh a = grid(5, 2, 0.0), b = grid(4, 3, 1.0);
  const Mesh out = mergeMeshes(a, b);
  ASSERT_EQ(out.faceCount(), a.faceCount() + b.faceCount());
  EXPECT_EQ(out.vertexCount(), a.vertexCount() + b.vertexCount());
  ASSERT_EQ(out.materials.size(), a.materials.size() + b.materials.size());
  EXPECT_EQ(out.materials[2].name, "m0");
  for (auto f : a.om().faces()) expectSameFace(a, f, out, f, 0);
  for (auto f : b.om().faces())
    expectSameFace(b, f, out, TriMesh::FaceHandle(int(a.faceCount()) + f.idx()), int(a.materials.size()));
  // a is copied exactly: its vertices in its order (an isolated vertex included) and each face's corners
  // in the same order from the same first corner, so its bytes are a's.
  Mesh ai = a;
  const auto iso = ai.editOm().add_vertex({-7.0, 3.0, 2.0});
  const Mesh outI = mergeMeshes(ai, b);
  ASSERT_EQ(outI.vertexCount(), ai.vertexCount() + b.vertexCount());
  EXPECT_EQ(outI.om().point(iso), OpenMesh::Vec3d(-7.0, 3.0, 2.0));
  for (auto v : ai.om().vertices()) EXPECT_EQ(outI.om().point(v), ai.om().point(v));
  for (auto f : ai.om().faces()) {
    auto h = ai.om().halfedge_handle(f), g = outI.om().halfedge_handle(f);
    for (int k = 0; k < 3; ++k, h = ai.om().next_halfedge_handle(h), g = outI.om().next_halfedge_handle(g)) {
      EXPECT_EQ(ai.om().to_vertex_handle(h), outI.om().to_vertex_handle(g));
      EXPECT_EQ(ai.om().texcoord2D(h), outI.om().texcoord2D(g));
    }
  }
  for (auto f : b.om().faces())
    expectSameFace(b, f, outI, TriMesh::FaceHandle(int(ai.faceCount()) + f.idx()), int(ai.materials.size()));
  // With an empty mesh on either side: a copy.
  const Mesh e;
  const Mesh left = mergeMeshes(e, b), right = mergeMeshes(a, e);
  ASSERT_EQ(left.faceCount(), b.faceCount());
  ASSERT_EQ(right.faceCount(), a.faceCount());
  for (auto f : b.om().faces()) expectSameFace(b, f, left, f, 0);
  for (auto f : a.om().faces()) expectSameFace(a, f, right, f, 0);
}
