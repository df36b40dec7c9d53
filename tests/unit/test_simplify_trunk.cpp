// Volume change of oak_medium's trunk (largest connected bark component) over 4 simplification levels
// (r doubling) for QEM vs volume-preserving placement (Loubet & Neyret 2017, Sec. 4.1: QEM shrinks,
// Lindstrom-Turk style volume preservation is better but fragile on thin parts). Issue 5 picks the
// default placement from these numbers. The trunk is an open cylinder: boundary vertices are locked,
// so the volume enclosed with fan caps on the (unchanged) boundary loops is well defined.
#include <cmath>
#include <queue>

#include "io/ReadMesh.hpp"
#include "simplify/edge_collapse.hpp"
#include "test_support.hpp"

using namespace lodgraph;
namespace S = lodgraph::simplify;
using Vec3 = OpenMesh::Vec3d;

namespace {

// Volume enclosed by the mesh closed with a fan cap (from the loop centroid) on every boundary loop.
double closedVolume(const TriMesh& om) {
  auto tet = [](const Vec3& a, const Vec3& b, const Vec3& c) { return OpenMesh::dot(a, OpenMesh::cross(b, c)) / 6.0; };
  double v = 0;
  for (auto f : om.faces()) {
    auto h = om.halfedge_handle(f);
    v += tet(om.point(om.from_vertex_handle(h)), om.point(om.to_vertex_handle(h)),
             om.point(om.to_vertex_handle(om.next_halfedge_handle(h))));
  }
  std::vector<char> seen(om.n_halfedges(), 0);
  for (auto h0 : om.halfedges()) {
    if (!om.is_boundary(h0) || seen[h0.idx()]) continue;
    std::vector<TriMesh::HalfedgeHandle> loop;
    for (auto h = h0; !seen[h.idx()]; h = om.next_halfedge_handle(h)) seen[h.idx()] = 1, loop.push_back(h);
    Vec3 c(0, 0, 0);
    for (auto h : loop) c += om.point(om.from_vertex_handle(h));
    c /= double(loop.size());
    for (auto h : loop) v += tet(om.point(om.from_vertex_handle(h)), om.point(om.to_vertex_handle(h)), c);
  }
  return v;
}

Mesh largestBarkComponent(const Mesh& m) {
  int bark = -1;
  for (size_t i = 0; i < m.materials.size(); ++i)
    if (m.materials[i].name == "bark") bark = int(i);
  EXPECT_GE(bark, 0) << "no 'bark' material";
  const TriMesh& om = m.om();
  std::vector<int> comp(om.n_faces(), -1);
  std::vector<size_t> sizes;
  for (auto f0 : om.faces()) {
    if (comp[f0.idx()] >= 0 || m.material[f0] != bark) continue;
    const int id = int(sizes.size());
    size_t n = 0;
    std::queue<TriMesh::FaceHandle> q;
    q.push(f0), comp[f0.idx()] = id;
    while (!q.empty()) {
      auto f = q.front();
      q.pop(), ++n;
      for (auto g : om.ff_range(f))
        if (comp[g.idx()] < 0 && m.material[g] == bark) comp[g.idx()] = id, q.push(g);
    }
    sizes.push_back(n);
  }
  const int best = int(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
  Mesh out;
  std::vector<TriMesh::VertexHandle> map(om.n_vertices());
  for (auto f : om.faces()) {
    if (comp[f.idx()] != best) continue;
    std::vector<TriMesh::VertexHandle> vs;
    for (auto v : om.fv_range(f)) {
      if (!map[v.idx()].is_valid()) map[v.idx()] = out.editOm().add_vertex(om.point(v));
      vs.push_back(map[v.idx()]);
    }
    auto g = out.addTriangle(vs[0], vs[1], vs[2]);
    EXPECT_TRUE(g.is_valid());
    out.macro[g] = 1;
  }
  return out;
}

}  // namespace

TEST(SimplifyTrunk, VolumeChangeQemVsVolume) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  auto rm = readMeshFile(lodgraph::test::assetPath("oak_medium/oak_medium.obj"), io::BuildOptions{}, intr);
  Mesh trunk = largestBarkComponent(rm.mesh);
  ASSERT_GT(trunk.faceCount(), 100u);
  const double v0 = closedVolume(trunk.om());
  ASSERT_GT(v0, 0.0);
  auto [lo, hi] = trunk.bounds();
  std::cout << "trunk: " << trunk.faceCount() << " faces, bbox " << (hi - lo) << ", closed volume " << v0 << "\n";
  double finalErr[2] = {0, 0};
  size_t totalCollapses[2] = {0, 0};
  for (int pl = 0; pl < 2; ++pl) {
    std::shared_ptr<const Mesh> cur = std::make_shared<Mesh>(trunk);
    double r = 0.5;
    for (int level = 1; level <= 4; ++level, r *= 2) {
      S::Options o;
      o.resolution = r;
      o.placement = pl ? S::Placement::Volume : S::Placement::Qem;
      S::Stats st;
      auto rec = S::simplifyMacroSurfaces(*cur, o, intr, &st);
      auto out = S::replayPrefilter(*rec, *cur, intr);
      const double dv = (closedVolume(out->om()) - v0) / v0;
      std::cout << (pl ? "volume" : "qem") << " level " << level << " r " << r << " collapses " << st.collapses
                << " faces " << out->faceCount() << " dV/V " << dv << "\n";
      totalCollapses[pl] += st.collapses;
      finalErr[pl] = dv;
      cur = out;
    }
  }
  EXPECT_GT(totalCollapses[0], 50u);
  EXPECT_GT(totalCollapses[1], 50u);
  // Volume placement is volume-neutral for collapses between free vertices; a collapse into a locked
  // (boundary) vertex has a fixed position and may change the volume slightly.
  EXPECT_LT(std::abs(finalErr[1]), 1e-3);
  EXPECT_LT(std::abs(finalErr[1]), 0.1 * std::abs(finalErr[0]));
}
