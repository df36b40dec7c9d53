// Macro-surface analysis (Loubet & Neyret 2017, Sec. 3.1, Fig. 6) on the real ez-tree assets at
// three resolutions chosen from each asset's size: leaves and twigs turn sub-resolution as r grows,
// the trunk stays macro while r is below about twice its radius (a cylinder of radius ρ has two
// components of I once r > 2ρ) and turns sub-resolution beyond.
#include <cstdio>
#include <map>

#include "classify/MacroSurfaces.hpp"
#include "lodgraph/bytes.hpp"
#include "lodgraph/data/mesh.hpp"
#include "io/mesh_soup.hpp"
#include "io/obj_reader.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::classify;

namespace {

struct Fractions {
  double all = 0, leaves = 0, bark = 0, trunk = -1;
};

void runAsset(const std::string& name) {
  Interrupter intr;
  io::MeshSoup soup = io::readObj(test::assetPath(name + "/" + name + ".obj"), intr);
  io::BuildStats st;
  Mesh m = io::buildMesh(soup, io::BuildOptions{}, st, intr);
  ASSERT_GT(m.faceCount(), 1000u);
  auto [lo, hi] = m.bounds();
  const double D = (hi - lo).norm();
  // Trunk: the bark faces in the bottom 8% of the height (y up) that are edge-connected, within
  // that slab, to the lowest bark face; radius = mean horizontal distance of their barycenters to
  // their mean.
  std::vector<OpenMesh::Vec3d> bary(m.faceCount());
  std::vector<char> slab(m.faceCount(), 0);
  int lowest = -1;
  for (auto f : m.om().faces()) {
    OpenMesh::Vec3d g(0, 0, 0);
    for (auto v : m.om().fv_range(f)) g += m.om().point(v) / 3.0;
    bary[f.idx()] = g;
    int mi = m.material[f];
    if (mi >= 0 && m.materials[mi].name == "bark" && g[1] < lo[1] + 0.08 * (hi[1] - lo[1])) {
      slab[f.idx()] = 1;
      if (lowest < 0 || g[1] < bary[lowest][1]) lowest = f.idx();
    }
  }
  std::vector<int> trunk;
  if (lowest >= 0) {
    std::vector<int> stack{lowest};
    slab[lowest] = 2;
    while (!stack.empty()) {
      int f = stack.back();
      stack.pop_back();
      trunk.push_back(f);
      for (auto g : m.om().ff_range(TriMesh::FaceHandle(f)))
        if (slab[g.idx()] == 1) {
          slab[g.idx()] = 2;
          stack.push_back(g.idx());
        }
    }
  }
  double trunkRadius = 0;
  if (!trunk.empty()) {
    OpenMesh::Vec3d c(0, 0, 0);
    for (int f : trunk) c += bary[f] / double(trunk.size());
    for (int f : trunk) trunkRadius += std::hypot(bary[f][0] - c[0], bary[f][2] - c[2]);
    trunkRadius /= double(trunk.size());
  }
  std::printf("%s: %zu faces, bbox diagonal D = %.3f, trunk %zu faces of mean radius %.3f\n", name.c_str(),
              m.faceCount(), D, trunk.size(), trunkRadius);
  // The same mesh as the cache loads it (deserializeMesh: another kernel edge numbering than the reader's).
  ByteWriter w;
  serializeMesh(m, w);
  ByteReader rd(w.bytes());
  auto loaded = deserializeMesh(rd);
  std::vector<Fractions> fr;
  std::vector<double> rs;
  for (double div : {200.0, 50.0, 12.0}) {
    const double r = D / div;
    ClassifyResult res = classifyMacroSurfaces(m, r, intr);
    EXPECT_TRUE(classifyMacroSurfaces(*loaded, r, intr).macro == res.macro) << name << " r " << r << ": cache-loaded copy";
    size_t nl = 0, ml = 0, nb = 0, mb = 0, mt = 0;
    for (auto f : m.om().faces()) {
      int mi = m.material[f];
      const std::string mat = mi >= 0 ? m.materials[mi].name : "";
      if (mat == "leaves") nl++, ml += res.macro[f.idx()];
      if (mat == "bark") nb++, mb += res.macro[f.idx()];
    }
    for (int f : trunk) mt += res.macro[f];
    Fractions x;
    x.all = double(res.macroFaces) / double(m.faceCount());
    x.leaves = nl ? double(ml) / double(nl) : 0;
    x.bark = nb ? double(mb) / double(nb) : 0;
    if (trunk.size() >= 10) x.trunk = double(mt) / double(trunk.size());
    std::printf("%s r=D/%g=%.4f: macro %.1f%% (leaves %.1f%%, bark %.1f%%, trunk %s%.1f%%), pieces %zu kept %zu, "
                "mean faces visited %.1f\n",
                name.c_str(), div, r, 100 * x.all, 100 * x.leaves, 100 * x.bark, x.trunk < 0 ? "n/a " : "",
                100 * std::max(0.0, x.trunk), res.pieceKept.size(), res.keptPieces,
                double(res.visitedFaces) / double(m.faceCount()));
    fr.push_back(x);
    rs.push_back(r);
  }
  // Monotone trends (generous margins: 2% of faces).
  for (size_t i = 1; i < fr.size(); ++i) {
    EXPECT_LE(fr[i].leaves, fr[i - 1].leaves + 0.02) << name;
    EXPECT_LE(fr[i].all, fr[i - 1].all + 0.02) << name;
  }
  EXPECT_GT(fr[0].leaves, 0.5) << name << ": leaves larger than r at the finest resolution";
  EXPECT_LT(fr[2].leaves, 0.05) << name << ": leaves are sub-resolution at the coarsest";
  EXPECT_LT(fr[2].all, 0.05) << name;
  if (trunk.size() >= 10) {
    for (size_t i = 0; i < fr.size(); ++i) {
      if (rs[i] < 1.5 * trunkRadius) EXPECT_GT(fr[i].trunk, 0.9) << name << " r " << rs[i] << " trunk radius " << trunkRadius;
      if (rs[i] > 2.5 * trunkRadius) EXPECT_LT(fr[i].trunk, 0.1) << name << " r " << rs[i] << " trunk radius " << trunkRadius;
    }
  }
}

}  // namespace

TEST(ClassifyAssets, OakMedium) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  runAsset("oak_medium");
}
TEST(ClassifyAssets, Bush1) {
  LODGRAPH_REQUIRE_SHARED("assets/bush_1");
  runAsset("bush_1");
}
TEST(ClassifyAssets, Trellis) {
  LODGRAPH_REQUIRE_SHARED("assets/trellis");
  runAsset("trellis");
}
