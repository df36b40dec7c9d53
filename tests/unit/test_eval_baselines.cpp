// Mesh-only baselines of the evaluation (issue 8): MeshoptSimplify / eval::meshoptToBytes.
// Properties: the compact bytes of the result fit the budget and come within a small factor of it; every output
// face carries exactly the attributes of one input face incident to its vertices (the documented rule), so two
// colour halves stay apart; disjoint quads (leaves) cannot be simplified by meshopt_simplify but can by
// meshopt_simplifySloppy; results are deterministic; budget pointers and bad input give clear errors.
#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <set>

#include "eval/MeshoptSimplify.hpp"
#include "eval/meshopt_baseline.hpp"
#include "export/lod_export.hpp"
#include "icosphere.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;

namespace {

Mesh meshOf(const std::vector<OpenMesh::Vec3d>& pts, const std::vector<std::array<int, 3>>& tris) {
  Mesh m;
  std::vector<TriMesh::VertexHandle> vh;
  for (auto& p : pts) vh.push_back(m.editOm().add_vertex(p));
  for (size_t i = 0; i < tris.size(); ++i) {
    auto f = m.addTriangle(vh[tris[i][0]], vh[tris[i][1]], vh[tris[i][2]]);
    EXPECT_TRUE(f.is_valid());
    m.source[f] = int32_t(i);
  }
  return m;
}

// A bumpy height field over [-1,1]^2 (n x n quads): not flat, so simplification keeps a spread of triangles.
Mesh bumpyGrid(int n) {
  std::vector<OpenMesh::Vec3d> pts;
  std::vector<std::array<int, 3>> tris;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      double x = -1 + 2.0 * i / n, y = -1 + 2.0 * j / n;
      pts.push_back({x, y, 0.15 * std::sin(5 * x) * std::cos(4 * y)});
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      int a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
      tris.push_back({a, b, c});
      tris.push_back({a, c, d});
    }
  return meshOf(pts, tris);
}

OpenMesh::Vec3d centroid(const Mesh& m, TriMesh::FaceHandle f) {
  OpenMesh::Vec3d c(0, 0, 0);
  for (auto v : m.om().fv_range(f)) c += m.om().point(v);
  return c / 3.0;
}

// Left half red with coverage 1, right half blue with coverage 0.25 (by face centroid).
void paintHalves(Mesh& m) {
  for (auto f : m.om().faces()) {
    bool left = centroid(m, f)[0] < 0;
    m.albedo[f] = left ? Rgb{0.9f, 0.1f, 0.1f} : Rgb{0.1f, 0.1f, 0.9f};
    m.coverage[f] = left ? 1.f : 0.25f;
    m.sggx[f] = left ? Sggx{1, 0, 0, 0, 0, 0} : Sggx{0, 1, 0, 0, 0, 0};
  }
}

// n disjoint random leaf quads (2 triangles each) in a unit cube.
Mesh leaves(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<OpenMesh::Vec3d> pts;
  std::vector<std::array<int, 3>> tris;
  for (int i = 0; i < n; ++i) {
    OpenMesh::Vec3d o(u(rng), u(rng), u(rng)), a(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5),
        b(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    a = a.normalized() * 0.03;
    b = (b - a.normalized() * (b | a.normalized())).normalized() * 0.03;
    int base = int(pts.size());
    pts.push_back(o), pts.push_back(o + a), pts.push_back(o + a + b), pts.push_back(o + b);
    tris.push_back({base, base + 1, base + 2});
    tris.push_back({base, base + 2, base + 3});
  }
  return meshOf(pts, tris);
}

std::string bytesOf(const Mesh& m) {
  ByteWriter w;
  serializeMesh(m, w);
  return w.take();
}

}  // namespace

TEST(MeshoptBaseline, FitsTheByteBudgetWithinASmallFactor) {
  Interrupter intr;
  Mesh in = bumpyGrid(48);  // 4608 triangles, 2401 vertices
  const size_t full = lodexport::compactMeshBytes(in.vertexCount(), in.faceCount());
  for (auto mode : {eval::MeshoptMode::Simplify, eval::MeshoptMode::Sloppy})
    for (double frac : {0.5, 0.2, 0.05}) {
      const size_t target = size_t(full * frac);
      auto r = eval::meshoptToBytes(in, mode, target, intr);
      SCOPED_TRACE(std::to_string(int(mode)) + " " + std::to_string(frac));
      EXPECT_TRUE(r.budgetMet);
      EXPECT_EQ(r.bytes, lodexport::compactMeshBytes(r.mesh.vertexCount(), r.mesh.faceCount()));
      EXPECT_LE(r.bytes, target);
      EXPECT_GE(double(r.bytes), 0.75 * double(target));  // bisection to 1/4096 of the faces: close to the budget
      EXPECT_LT(r.trianglesOut, in.faceCount());
      EXPECT_EQ(r.trianglesIn, in.faceCount());
      // Every output vertex is an input vertex (meshoptimizer never moves vertices).
      std::set<std::array<double, 3>> inPts;
      for (auto v : in.om().vertices()) inPts.insert({in.om().point(v)[0], in.om().point(v)[1], in.om().point(v)[2]});
      for (auto v : r.mesh.om().vertices())
        ASSERT_TRUE(inPts.count({r.mesh.om().point(v)[0], r.mesh.om().point(v)[1], r.mesh.om().point(v)[2]}));
    }
}

TEST(MeshoptBaseline, BudgetAboveTheInputKeepsTheInput) {
  Interrupter intr;
  Mesh in = bumpyGrid(8);
  paintHalves(in);
  const size_t full = lodexport::compactMeshBytes(in.vertexCount(), in.faceCount());
  auto r = eval::meshoptToBytes(in, eval::MeshoptMode::Simplify, full, intr);
  EXPECT_TRUE(r.budgetMet);
  EXPECT_EQ(r.bytes, full);
  ASSERT_EQ(r.mesh.faceCount(), in.faceCount());
  for (auto f : r.mesh.om().faces()) {  // same faces, each its own source
    EXPECT_EQ(r.mesh.source[f], f.idx());
    EXPECT_EQ(r.mesh.albedo[f], in.albedo[TriMesh::FaceHandle(f.idx())]);
  }
}

TEST(MeshoptBaseline, OutputFacesCarryTheAttributesOfAnIncidentSourceFace) {
  Interrupter intr;
  Mesh in = bumpyGrid(40);
  paintHalves(in);
  const size_t full = lodexport::compactMeshBytes(in.vertexCount(), in.faceCount());
  for (auto mode : {eval::MeshoptMode::Simplify, eval::MeshoptMode::Sloppy}) {
    auto r = eval::meshoptToBytes(in, mode, full / 6, intr);
    ASSERT_TRUE(r.budgetMet);
    const Mesh& o = r.mesh;
    ASSERT_GT(o.faceCount(), 20u);
    double leftArea = 0, leftRed = 0, rightArea = 0, rightBlue = 0;
    for (auto f : o.om().faces()) {
      const int s = o.source[f];
      ASSERT_GE(s, 0);
      ASSERT_LT(size_t(s), in.faceCount());
      TriMesh::FaceHandle sf(s);
      // Exactly the source face's attributes (the source ids of the test mesh are the face indices).
      EXPECT_EQ(o.albedo[f], in.albedo[sf]);
      EXPECT_EQ(o.coverage[f], in.coverage[sf]);
      EXPECT_EQ(o.sggx[f], in.sggx[sf]);
      // The source face touches one of the output face's vertices.
      bool touches = false;
      for (auto ov : o.om().fv_range(f))
        for (auto iv : in.om().fv_range(sf)) touches |= (o.om().point(ov) == in.om().point(iv));
      EXPECT_TRUE(touches);
      // Colour halves: faces clearly inside a half keep that half's colour.
      const double x = centroid(o, f)[0], a = o.faceArea(f);
      const bool red = o.albedo[f][0] > 0.5f;
      if (x < -0.15) leftArea += a, leftRed += red ? a : 0;
      if (x > 0.15) rightArea += a, rightBlue += red ? 0 : a;
    }
    ASSERT_GT(leftArea, 0);
    ASSERT_GT(rightArea, 0);
    EXPECT_GE(leftRed / leftArea, 0.95) << int(mode);
    EXPECT_GE(rightBlue / rightArea, 0.95) << int(mode);
  }
}

TEST(MeshoptBaseline, SloppyReachesBudgetsSimplifyCannotOnDisjointQuads) {
  Interrupter intr;
  Mesh in = leaves(1500, 7);  // 3000 triangles, 6000 vertices, every quad its own component
  const size_t full = lodexport::compactMeshBytes(in.vertexCount(), in.faceCount());
  const size_t target = size_t(0.13 * full);
  // Error limited as gltfpack does (1% of the extents; a leaf is 3% of them): no collapse inside a quad is
  // within the limit, and quads cannot merge, so nothing simplifies and the budget is out of reach.
  auto simp = eval::meshoptToBytes(in, eval::MeshoptMode::Simplify, target, intr, 0.01f);
  EXPECT_FALSE(simp.budgetMet);
  EXPECT_EQ(simp.minimumTriangles, in.faceCount());
  EXPECT_EQ(simp.trianglesOut, in.faceCount());
  EXPECT_GT(simp.bytes, target);
  EXPECT_LE(simp.relativeError, 0.01f);
  // Which leaf (quad) each input position belongs to, to see whether an output triangle joins two leaves.
  std::map<std::array<double, 3>, int> leafOf;
  for (auto v : in.om().vertices()) leafOf[{in.om().point(v)[0], in.om().point(v)[1], in.om().point(v)[2]}] = v.idx() / 4;
  auto joiningTriangles = [&](const Mesh& o) {
    size_t n = 0;
    for (auto f : o.om().faces()) {
      std::set<int> l;
      for (auto v : o.om().fv_range(f)) l.insert(leafOf.at({o.om().point(v)[0], o.om().point(v)[1], o.om().point(v)[2]}));
      n += l.size() > 1;
    }
    return n;
  };
  // Unbounded error: meshopt_simplify meets the budget only by collapsing leaves away (border collapses) -- it
  // never joins two leaves (topology preserving).
  auto del = eval::meshoptToBytes(in, eval::MeshoptMode::Simplify, target, intr, 0.f);
  EXPECT_TRUE(del.budgetMet);
  EXPECT_EQ(joiningTriangles(del.mesh), 0u);
  // Sloppy clustering merges leaves: the budget is met with triangles joining several leaves.
  auto sloppy = eval::meshoptToBytes(in, eval::MeshoptMode::Sloppy, target, intr);
  EXPECT_TRUE(sloppy.budgetMet);
  EXPECT_LE(sloppy.bytes, target);
  EXPECT_GE(double(sloppy.bytes), 0.5 * double(target));
  EXPECT_GT(joiningTriangles(sloppy.mesh), sloppy.mesh.faceCount() / 2);
}

TEST(MeshoptBaseline, Deterministic) {
  Interrupter intr;
  Mesh in = bumpyGrid(32);
  paintHalves(in);
  const size_t full = lodexport::compactMeshBytes(in.vertexCount(), in.faceCount());
  for (auto mode : {eval::MeshoptMode::Simplify, eval::MeshoptMode::Sloppy}) {
    auto a = eval::meshoptToBytes(in, mode, full / 5, intr);
    auto b = eval::meshoptToBytes(Mesh(in), mode, full / 5, intr);
    EXPECT_EQ(bytesOf(a.mesh), bytesOf(b.mesh));
    EXPECT_EQ(a.calls, b.calls);
  }
}

TEST(MeshoptBaseline, BudgetPointer) {
  Json man = {{"levels", Json::array({{{"compact_bytes", 100}}, {{"compact_bytes", 250.0}}})}, {"a/b", {{"c~d", 7}}}};
  EXPECT_EQ(resolveBudgetPointer(man, "/levels/-/compact_bytes"), 250.0);
  EXPECT_EQ(resolveBudgetPointer(man, "/levels/0/compact_bytes"), 100.0);
  EXPECT_EQ(resolveBudgetPointer(man, "/a~1b/c~0d"), 7.0);
  EXPECT_THROW(resolveBudgetPointer(man, "/levels/2/compact_bytes"), InputError);
  EXPECT_THROW(resolveBudgetPointer(man, "/levels/-/bytes"), InputError);
  EXPECT_THROW(resolveBudgetPointer(man, "/levels"), InputError);
  EXPECT_THROW(resolveBudgetPointer(man, "levels"), ParamError);
  EXPECT_THROW(resolveBudgetPointer(Json{{"x", -3}}, "/x"), InputError);
}

namespace {
const char* kNodeGraph = R"({"version": 1, "vars": {"input": "", "target": 0, "pointer": "/levels/-/compact_bytes"}, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": "${input}"}},
  "simp": {"type": "MeshoptSimplify", "params": {"mode": "sloppy", "target_bytes": "${target}", "budget_pointer": "${pointer}", "max_error": 0},
           "inputs": {"mesh": "read.mesh"}}}})";
}

TEST(MeshoptSimplifyNode, ThroughTheEngineAndErrors) {
  TempDir t;
  {
    std::ofstream o(t / "grid.obj");
    const int n = 20;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) o << "v " << i << " " << j << " " << ((i * 7 + j * 3) % 5) * 0.3 << "\n";
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        int a = j * (n + 1) + i + 1;
        o << "f " << a << " " << a + 1 << " " << a + n + 2 << " " << a + n + 1 << "\n";
      }
  }
  RunOptions opt;
  opt.cacheDir = t / "cache";
  {
    Graph g = parseGraph(kNodeGraph, "", {{"input", t / "grid.obj"}, {"target", "3000"}});
    Engine e(g, opt);
    e.run();
    auto stats = e.output("simp", "stats").as<Table>()->data;
    auto mesh = e.output("simp", "mesh").as<Mesh>();
    EXPECT_EQ(stats["triangles_in"].get<size_t>(), 800u);
    EXPECT_EQ(stats["target_bytes"].get<size_t>(), 3000u);
    EXPECT_TRUE(stats["budget_met"].get<bool>());
    EXPECT_LE(stats["bytes"].get<size_t>(), 3000u);
    EXPECT_EQ(stats["bytes"].get<size_t>(), lodexport::compactMeshBytes(mesh->vertexCount(), mesh->faceCount()));
    EXPECT_EQ(stats["mode"], "sloppy");
  }
  {  // target 0 and no budget table: a ParamError naming target_bytes
    Graph g = parseGraph(kNodeGraph, "", {{"input", t / "grid.obj"}});
    Engine e(g, opt);
    try {
      e.run();
      FAIL() << "expected an error";
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find("budget"), std::string::npos) << err.what();
    }
  }
}

TEST(MeshoptBaselineAssets, PlainSimplificationStallsOnOakLeaves) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  TempDir t;
  const char* g = R"({"version": 1, "vars": {"input": ""}, "nodes": {"read": {"type": "ReadMesh", "params": {"path": "${input}"}}}})";
  RunOptions opt;
  opt.cacheDir = t / "cache";
  Graph graph = parseGraph(g, "", {{"input", lodgraph::test::assetPath("oak_medium/oak_medium.obj")}});
  Engine e(graph, opt);
  e.run();
  auto in = e.output("read", "mesh").as<Mesh>();
  Interrupter intr;
  const size_t full = eval::compactBytes(*in);
  const size_t target = size_t(0.13 * full);
  auto simp = eval::meshoptToBytes(*in, eval::MeshoptMode::Simplify, target, intr, 0.01f);
  auto sloppy = eval::meshoptToBytes(*in, eval::MeshoptMode::Sloppy, target, intr);
  const double minFrac = double(simp.minimumTriangles) / double(in->faceCount());
  std::printf("oak_medium: %zu triangles; meshopt_simplify minimum %.1f%% of the faces; sloppy to 13%% bytes: %.1f%% faces\n",
              in->faceCount(), 100 * minFrac, 100.0 * sloppy.trianglesOut / double(in->faceCount()));
  EXPECT_FALSE(simp.budgetMet);
  EXPECT_GT(minFrac, 0.5);  // the leaf quads (most of the faces) are disjoint: measured ~82% with gltfpack
  EXPECT_TRUE(sloppy.budgetMet);
  EXPECT_LE(sloppy.bytes, target);
}
