// The hybrid LoD chain end to end (examples/tree/lod.graph.json, the graph behind `lodgraph lod`) on
// lodgraph's procedural tree: incremental re-runs (nothing changed, a level's param, a colour-only
// texture edit) recompute exactly the expected nodes and give the bytes of a cold run; the outputs
// satisfy the chain's invariants (Loubet & Neyret 2017 Sec. 4.1 resolution-bounded collapses, Sec. 5 voxels
// at r_k on one shared grid with the 8:1 correspondence of Sec. 6.2, occlusion conservation, transition
// data consistent with the meshes) and manifest.json validates against schemas/manifest.schema.json.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <OpenImageIO/imageio.h>
#include <openvdb/openvdb.h>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "asset/GenerateTree.hpp"
#include "lodgraph/lodgraph.hpp"
#include "simplify/edge_collapse.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

constexpr int kLevels = 3;
constexpr double kR0 = 0.25;  // the tree's bounding box is 8 units wide: 32 voxels at level 0

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string& chainGraphText() {
  static const std::string s = slurp(std::string(LODGRAPH_SOURCE_DIR) + "/examples/tree/lod.graph.json");
  return s;
}

std::set<std::string> computedIds(const RunReport& r) {
  std::set<std::string> s;
  for (auto& n : r.nodes)
    if (n.status == "computed") s.insert(n.id);
  return s;
}

std::string join(const std::set<std::string>& s) {
  std::string out;
  for (auto& x : s) out += " " + x;
  return out;
}

// Every file under dir (relative path -> bytes), except the asset folder.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> m;
  for (auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = slurp(e.path().string());
  return m;
}

// Rewrites an RGB(A) PNG with other colours (each colour channel c -> 1 - c), alpha untouched.
void recolour(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  ASSERT_TRUE(in) << path;
  OIIO::ImageSpec spec = in->spec();
  std::vector<float> px(size_t(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()));
  in->close();
  for (size_t i = 0; i < px.size(); ++i)
    if (int(i % spec.nchannels) < 3) px[i] = 1.f - px[i];
  auto out = OIIO::ImageOutput::create(path);
  OIIO::ImageSpec os(spec.width, spec.height, spec.nchannels, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(path, os));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
}

struct Chain {
  TempDir dir;
  std::string input, out;
  Chain() {
    TreeParams p;
    p.textureSize = 64;
    for (auto& f : generateTree(p, dir / "asset").files) writeFileAtomic(f.path, f.bytes);
    input = dir / "asset/tree.obj";
    out = dir / "out";
  }
  std::map<std::string, std::string> sets(std::map<std::string, std::string> extra = {}) const {
    std::map<std::string, std::string> s{{"input", input}, {"out", out}, {"levels", std::to_string(kLevels)},
                                         {"r0", "0.25"},   {"rays", "64"}, {"attribute_hits", "16"}};
    for (auto& [k, v] : extra) s[k] = v;
    return s;
  }
};

// A run whose engine stays alive so node outputs can be inspected.
struct ChainRun {
  std::unique_ptr<Graph> graph;
  std::unique_ptr<Engine> engine;
  RunReport report;
  template <class T>
  std::shared_ptr<const T> out(const std::string& node, const std::string& port) {
    return engine->output(node, port).as<T>();
  }
};

ChainRun runChain(const std::map<std::string, std::string>& sets, const std::string& cacheDir) {
  ChainRun r;
  r.graph = std::make_unique<Graph>(parseGraph(chainGraphText(), std::string(LODGRAPH_SOURCE_DIR) + "/examples/tree/lod.graph.json", sets));
  RunOptions o;
  o.cacheDir = cacheDir;
  r.engine = std::make_unique<Engine>(*r.graph, o);
  r.report = r.engine->run();
  return r;
}

std::string lod(int k, const std::string& node) { return "lod" + std::to_string(k) + "/" + node; }

// (a) A re-run with nothing changed computes nothing and leaves every output byte-identical.
TEST(Chain, RerunWithNothingChangedComputesNothing) {
  Chain c;
  ChainRun cold = runChain(c.sets(), c.dir / "cache");
  EXPECT_EQ(cold.report.cached(), 0);
  auto before = snapshot(c.out);
  for (int k = 0; k < kLevels; ++k)
    for (const char* ext : {".ply", ".obj", ".mtl", ".vdb"})
      EXPECT_TRUE(before.count("lod" + std::to_string(k) + ext)) << "missing lod" << k << ext;
  EXPECT_TRUE(before.count("manifest.json"));

  ChainRun again = runChain(c.sets(), c.dir / "cache");
  EXPECT_EQ(again.report.computed(), 0) << join(computedIds(again.report));
  EXPECT_TRUE(again.report.written.empty());
  EXPECT_EQ(again.report.unchanged.size(), before.size());
  EXPECT_EQ(snapshot(c.out), before);
}

// Content hash of every output port of every node ("id.port"), from the engine's values.
std::map<std::string, Hash128> outputHashes(ChainRun& r) {
  std::map<std::string, Hash128> h;
  for (auto& n : r.graph->nodes)
    for (auto& port : n.type->outputs) {
      Value v = r.engine->output(n.id, port.name);
      ByteWriter w;
      v.type->serialize(v.data.get(), w);
      h[n.id + "." + port.name] = hashBytes(w.bytes());
    }
  return h;
}

// Early-cutoff oracle: a node must recompute iff one of its params or external inputs changed (`changed`) or
// the bytes on one of its input ports differ between the two runs.
std::set<std::string> mustRecompute(const Graph& g, const std::map<std::string, Hash128>& before,
                                    const std::map<std::string, Hash128>& after, const std::set<std::string>& changed) {
  std::set<std::string> s;
  for (auto& n : g.nodes) {
    bool c = changed.count(n.id) > 0;
    for (auto& [port, ref] : n.inputs) c = c || before.at(ref.node + "." + ref.port) != after.at(ref.node + "." + ref.port);
    if (c) s.insert(n.id);
  }
  return s;
}

}  // namespace

// (b) A param of level k recomputes nodes of levels >= k only (plus the manifest that folds them).
TEST(Chain, LevelParamRecomputesOnlyThatLevelAndLater) {
  Chain c;
  ChainRun base = runChain(c.sets(), c.dir / "cache");
  auto h0 = outputHashes(base);

  // Rays of level 1: only level 1's ray casting and what consumes it; the manifest entries of levels >= 1.
  ChainRun rays = runChain(c.sets({{"override_level", "1"}, {"override_rays", "48"}}), c.dir / "cache");
  EXPECT_EQ(computedIds(rays.report),
            (std::set<std::string>{"lod1/voxelize", "lod1/aggregate", "lod1/vdb", "lod1/manifest", "lod2/manifest", "manifest_json"}))
      << join(computedIds(rays.report));
  EXPECT_NE(rays.report.find("lod1/voxelize")->reason.find("rays"), std::string::npos) << rays.report.find("lod1/voxelize")->reason;

  // The resolution of level 1 (classification, simplification, voxels): level 1's mesh changes, so level 2
  // changes too; nothing of level 0 or above the repeat block recomputes, except the manifest.
  ChainRun res = runChain(c.sets({{"override_level", "1"}, {"override_r", "0.75"}}), c.dir / "cache");
  auto ids = computedIds(res.report);
  for (auto& id : ids) EXPECT_TRUE(id.rfind("lod1/", 0) == 0 || id.rfind("lod2/", 0) == 0 || id == "manifest_json") << id;
  for (const char* n : {"classify", "simplify", "voxelize", "aggregate", "macro_attr", "ply", "vdb", "manifest"})
    EXPECT_TRUE(ids.count(lod(1, n))) << n;
  for (const char* n : {"classify", "simplify", "voxelize", "aggregate", "manifest"}) EXPECT_TRUE(ids.count(lod(2, n))) << n;
  // Exactly the nodes whose params or input bytes changed (early cutoff stops the rest).
  EXPECT_EQ(ids, mustRecompute(*res.graph, h0, outputHashes(res), {"lod1/classify", "lod1/simplify", "lod1/voxelize", "lod1/manifest"}));
}

// Same inputs and params -> same bytes, whether a node's inputs were computed in the run or loaded from the
// cache: a cache-loaded mesh has another kernel edge numbering than the reader's (deserializeMesh re-adds each
// face from its first corner), and level 0's classification and simplification recompute here over the cached
// asset mesh at r 1.0, where the tree's regular cylinders have exact collapse-cost ties (Simplify v2 broke them by
// the kernel edge index and failed here). The result must equal a cold run with the same params, port for port.
TEST(Chain, RecomputeOverCachedInputsMatchesColdRun) {
  Chain c;
  runChain(c.sets(), c.dir / "cache");
  const auto sets = c.sets({{"override_level", "0"}, {"override_r", "1.0"}});
  ChainRun warm = runChain(sets, c.dir / "cache");
  EXPECT_EQ(warm.report.find("read")->status, "cached");
  EXPECT_NE(warm.report.find(lod(0, "simplify"))->status, "cached");
  ChainRun cold = runChain(sets, c.dir / "cold-cache");
  EXPECT_EQ(cold.report.cached(), 0);
  const auto hw = outputHashes(warm), hc = outputHashes(cold);
  for (auto& [port, h] : hc) EXPECT_EQ(hw.at(port), h) << port;
}

// (c) + (d) A colour-only texture edit recomputes baking, the replayed pre-filtering, the voxel attribute
// aggregation and the exports only; the result equals a cold run with the edited texture, byte for byte.
TEST(Chain, TextureEditReplaysAttributesOnlyAndMatchesColdRun) {
  Chain c;
  ChainRun base = runChain(c.sets(), c.dir / "cache");
  auto h0 = outputHashes(base);
  auto before = snapshot(c.out);
  recolour(c.dir / "asset/tree_bark.png");
  ChainRun edit = runChain(c.sets(), c.dir / "cache");
  auto ids = computedIds(edit.report);
  // Only attribute and export nodes may run ...
  const std::set<std::string> allowed{"replay", "macro_attr", "leave_attr", "vox_attr", "aggregate", "ply", "obj", "vdb", "manifest"};
  for (auto& id : ids) {
    auto slash = id.find('/');
    EXPECT_TRUE(id == "bake" || id == "manifest_json" || (slash != std::string::npos && allowed.count(id.substr(slash + 1))))
        << id << " recomputed after a colour-only texture edit";
  }
  // ... never reading, coverage, classification, collapses, face subsets of geometry or ray casting ...
  for (const char* n : {"read", "geometry", "nothing"}) EXPECT_EQ(edit.report.find(n)->status, "cached") << n;
  for (int k = 0; k < kLevels; ++k)
    for (const char* n : {"classify", "simplify", "macro_geo", "leave_geo", "vox_geo", "voxelize"})
      EXPECT_EQ(edit.report.find(lod(k, n))->status, "cached") << lod(k, n);
  // ... and exactly those whose input bytes changed (the texture is external state of bake and the manifest).
  EXPECT_EQ(ids, mustRecompute(*edit.graph, h0, outputHashes(edit), {"bake", "manifest_json"})) << join(ids);
  for (const char* n : {"bake", "lod0/replay", "lod0/macro_attr", "lod0/leave_attr", "lod0/aggregate", "lod0/ply", "lod0/vdb"})
    EXPECT_TRUE(ids.count(n)) << n;
  // Inside the bake, only the items (face blocks) of materials that read the edited bark texture are re-baked.
  EXPECT_GE(edit.report.find("bake")->itemsComputed, 1);
  EXPECT_GE(edit.report.find("bake")->itemsCached, 1);
  EXPECT_EQ(base.report.find("bake")->itemsCached, 0);
  auto edited = snapshot(c.out);
  EXPECT_NE(edited.at("lod0.ply"), before.at("lod0.ply"));  // the bark albedo did change
  EXPECT_NE(edited.at("lod0.vdb"), before.at("lod0.vdb"));

  fs::remove_all(c.out);
  ChainRun cold = runChain(c.sets(), c.dir / "cold-cache");
  EXPECT_EQ(cold.report.cached(), 0);
  auto coldFiles = snapshot(c.out);
  ASSERT_EQ(coldFiles.size(), edited.size());
  for (auto& [name, bytes] : edited) EXPECT_TRUE(coldFiles.at(name) == bytes) << name << " differs from a cold run";
}

// (e) Invariants of the outputs per level.
class ChainOutputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    chain_ = new Chain();
    run_ = new ChainRun(runChain(chain_->sets(), chain_->dir / "cache"));
    manifest_ = new Json(Json::parse(slurp(chain_->out + "/manifest.json")));
    ensureOpenVdbInitialized();
  }
  static void TearDownTestSuite() {
    delete manifest_;
    delete run_;
    delete chain_;
  }
  static double r(int k) { return kR0 * std::ldexp(1.0, k); }
  static openvdb::GridPtrVecPtr readVdb(int k) {
    openvdb::io::File f(chain_->out + "/lod" + std::to_string(k) + ".vdb");
    f.open();
    auto grids = f.getGrids();
    f.close();
    return grids;
  }
  static openvdb::FloatGrid::Ptr gridOf(const openvdb::GridPtrVecPtr& g, const std::string& name) {
    for (auto& x : *g)
      if (x->getName() == name) return openvdb::gridPtrCast<openvdb::FloatGrid>(x);
    return nullptr;
  }
  static openvdb::Vec3SGrid::Ptr vecGridOf(const openvdb::GridPtrVecPtr& g, const std::string& name) {
    for (auto& x : *g)
      if (x->getName() == name) return openvdb::gridPtrCast<openvdb::Vec3SGrid>(x);
    return nullptr;
  }
  // Pocc per voxel from the VDB's density and SGGX grids: 1 - (1/4pi) Int exp(-rho sigma(w) r) dw, sigma(w) =
  // sqrt(w^T S w) (Sec. 5.4), on a 400-direction Fibonacci sphere.
  static std::vector<std::pair<openvdb::Coord, double>> poccGrid(const openvdb::GridPtrVecPtr& grids, double rk) {
    std::vector<openvdb::Vec3d> dirs;
    const int nd = 400;
    for (int i = 0; i < nd; ++i) {
      double z = 1 - (2 * i + 1.0) / nd, rho = std::sqrt(1 - z * z), phi = i * 2.399963229728653;
      dirs.push_back({rho * std::cos(phi), rho * std::sin(phi), z});
    }
    auto dens = gridOf(grids, "density");
    auto dg = vecGridOf(grids, "sggx_diag"), og = vecGridOf(grids, "sggx_offdiag");
    std::vector<std::pair<openvdb::Coord, double>> out;
    if (!dens || !dg || !og) return out;
    auto da = dg->getConstAccessor(), oa = og->getConstAccessor();
    for (auto it = dens->cbeginValueOn(); it; ++it) {
      auto c = it.getCoord();
      auto d = da.getValue(c), o = oa.getValue(c);
      double mean = 0;
      for (auto& w : dirs) {
        double q = d[0] * w[0] * w[0] + d[1] * w[1] * w[1] + d[2] * w[2] * w[2] +
                   2 * (o[0] * w[0] * w[1] + o[1] * w[0] * w[2] + o[2] * w[1] * w[2]);
        mean += std::exp(-double(*it) * std::sqrt(std::max(q, 0.0)) * rk);
      }
      out.push_back({c, 1 - mean / nd});
    }
    return out;
  }
  static Chain* chain_;
  static ChainRun* run_;
  static Json* manifest_;
};
Chain* ChainOutputs::chain_ = nullptr;
ChainRun* ChainOutputs::run_ = nullptr;
Json* ChainOutputs::manifest_ = nullptr;

// Sec. 4.1: a collapse is legal only if every resulting edge is no longer than r_k. So an edge of LoD k longer
// than r_k can only be an edge of LoD k-1 that no collapse touched: same two end points, same positions.
TEST_F(ChainOutputs, LongEdgesOfEachLodAreUntouchedEdgesOfThePreviousLod) {
  for (int k = 0; k < kLevels; ++k) {
    auto rec = run_->out<CollapseRecord>(lod(k, "simplify"), "record");
    auto in = run_->out<Mesh>(lod(k, "classify"), "mesh");
    auto stats = run_->out<Table>(lod(k, "simplify"), "stats")->data;
    const Mesh& outm = *rec->geometry;
    const double rk = r(k) * (1 + 1e-9);
    ASSERT_EQ(stats.at("output_faces").get<size_t>(), outm.faceCount());
    if (k == 0) EXPECT_GT(stats.at("collapses").get<size_t>(), 0u);
    std::set<std::pair<int, int>> untouched;
    for (auto e : in->om().edges()) {
      auto h = in->om().halfedge_handle(e, 0);
      int a = in->om().from_vertex_handle(h).idx(), b = in->om().to_vertex_handle(h).idx();
      if ((in->om().point(TriMesh::VertexHandle(a)) - in->om().point(TriMesh::VertexHandle(b))).norm() <= rk) continue;
      int oa = rec->vertexMap[a], ob = rec->vertexMap[b];
      if (outm.om().point(TriMesh::VertexHandle(oa)) == in->om().point(TriMesh::VertexHandle(a)) &&
          outm.om().point(TriMesh::VertexHandle(ob)) == in->om().point(TriMesh::VertexHandle(b)))
        untouched.insert({std::min(oa, ob), std::max(oa, ob)});
    }
    size_t longEdges = 0;
    for (auto e : outm.om().edges()) {
      auto h = outm.om().halfedge_handle(e, 0);
      int a = outm.om().from_vertex_handle(h).idx(), b = outm.om().to_vertex_handle(h).idx();
      if ((outm.om().point(TriMesh::VertexHandle(a)) - outm.om().point(TriMesh::VertexHandle(b))).norm() <= rk) continue;
      ++longEdges;
      EXPECT_TRUE(untouched.count({std::min(a, b), std::max(a, b)})) << "lod" << k << ": edge " << a << "-" << b << " longer than r_k";
    }
    // The exported LoD is the simplified macro-surface mesh: no more faces than LoD k-1's macro faces, fewer when
    // collapses happened.
    auto cst = run_->out<Table>(lod(k, "classify"), "stats")->data;
    const size_t lodFaces = run_->out<Mesh>(lod(k, "macro_attr"), "mesh")->faceCount();
    const size_t collapses = stats.at("collapses").get<size_t>();
    if (collapses) EXPECT_LT(lodFaces, cst.at("macro_faces").get<size_t>()) << "lod" << k;
    else EXPECT_EQ(lodFaces, cst.at("macro_faces").get<size_t>()) << "lod" << k;
    std::printf("lod%d: %zu collapses, %zu edges longer than r_k (all untouched)\n", k, collapses, longEdges);
  }
}

// Sec. 5 / 6.2: voxel size r_k, one grid origin for all levels, 8:1 correspondence, read back from the .vdb files.
TEST_F(ChainOutputs, VoxelGridsShareOneOriginWithEightToOneCorrespondence) {
  std::vector<openvdb::FloatGrid::Ptr> dens;
  for (int k = 0; k < kLevels; ++k) {
    auto g = gridOf(readVdb(k), "density");
    ASSERT_TRUE(g) << "lod" << k;
    const auto& xf = g->transform();
    EXPECT_NEAR(xf.voxelSize()[0], r(k), 1e-12 * r(k));
    EXPECT_NEAR(xf.voxelSize()[1], r(k), 1e-12 * r(k));
    EXPECT_NEAR(xf.voxelSize()[2], r(k), 1e-12 * r(k));
    EXPECT_GT(g->activeVoxelCount(), 0u);
    dens.push_back(g);
  }
  const auto o0 = dens[0]->transform().indexToWorld(openvdb::Vec3d(-0.5));
  for (int k = 0; k + 1 < kLevels; ++k) {
    const auto& fine = dens[k]->transform();
    const auto& coarse = dens[k + 1]->transform();
    const auto ok = coarse.indexToWorld(openvdb::Vec3d(-0.5));
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(ok[a], o0[a], 1e-9) << "origin of lod" << k + 1;
    // Voxel i of level k+1 spans exactly voxels 2i .. 2i+1 of level k, per axis.
    for (int i : {-7, -1, 0, 1, 5, 13}) {
      auto lo = coarse.indexToWorld(openvdb::Vec3d(i - 0.5)), hi = coarse.indexToWorld(openvdb::Vec3d(i + 0.5));
      auto flo = fine.indexToWorld(openvdb::Vec3d(2 * i - 0.5)), fhi = fine.indexToWorld(openvdb::Vec3d(2 * i + 1.5));
      for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lo[a], flo[a], 1e-9);
        EXPECT_NEAR(hi[a], fhi[a], 1e-9);
      }
    }
    // Level k+1 voxelizes a superset of level k's geometry with larger voxels and rays, so the occlusion of level k
    // lies in occupied voxels of level k+1: a parent can be empty only where level k saw a few stray hits (the
    // ray origins' Gaussian tail reaching geometry 2-3 voxels away), i.e. a small share of the occlusion.
    auto acc = dens[k + 1]->getConstAccessor();
    const auto pocc = poccGrid(readVdb(k), r(k));
    double all = 0, withParent = 0;
    for (auto& [c, p] : pocc) {
      openvdb::Coord parent(c.x() >> 1, c.y() >> 1, c.z() >> 1);  // floor(j / 2), also for negative j
      all += p;
      if (acc.isValueOn(parent)) withParent += p;
    }
    EXPECT_GE(withParent, 0.99 * all) << "lod" << k << ": " << withParent << "/" << all;
    // And the manifest states the same grid.
    const auto& mv = manifest_->at("levels")[k + 1].at("voxels");
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(mv.at("origin")[a].get<double>(), o0[a], 1e-9);
    EXPECT_NEAR(mv.at("voxel_size").get<double>(), r(k + 1), 1e-12);
  }
}

// Occlusion (Sec. 5.2): Pocc of a voxel = 1 - (1/4pi) Int exp(-rho sigma(w) r) dw, recomputed from the VDB's
// density and SGGX grids. For thin geometry sum_v Pocc_v r^2 = (1/2) * (coverage-weighted area voxelized)
// (Cauchy: a random segment of length r in a voxel crosses a double-sided surface element dA with probability
// r dA / (2 r^3)), independent of r; saturation in dense voxels can only lower it. So the ratio E_k =
// sum Pocc r_k^2 / (A_k / 2) must be at most ~1 and must not collapse from level to level.
TEST_F(ChainOutputs, TotalOcclusionIsRoughlyConservedAcrossLevels) {
  std::vector<double> ratio;
  for (int k = 0; k < kLevels; ++k) {
    auto grids = readVdb(k);
    const auto pocc = poccGrid(grids, r(k));
    ASSERT_FALSE(pocc.empty());
    double occ = 0;
    for (auto& [c, p] : pocc) occ += p * r(k) * r(k);
    auto vox = run_->out<Mesh>(lod(k, "vox_geo"), "mesh");
    double area = 0;
    for (auto f : vox->om().faces()) area += vox->faceArea(f) * vox->coverage[f];
    ASSERT_GT(area, 0);
    ratio.push_back(occ / (0.5 * area));
    std::printf("lod%d: sum Pocc r^2 = %.4f, A/2 = %.4f, ratio %.3f, voxels %zu\n", k, occ, 0.5 * area, ratio.back(),
                pocc.size());
  }
  for (int k = 0; k < kLevels; ++k) {
    EXPECT_LT(ratio[k], 1.15) << "lod" << k;
    EXPECT_GT(ratio[k], 0.35) << "lod" << k;
    if (k) EXPECT_GT(ratio[k] / ratio[k - 1], 0.6) << "lod" << k;
  }
}

// Sec. 6.2 transition data: the vertex map carries each parent face's corners onto its child face; faces are
// either fading (voxelized from now on), parents of a LoD face, or collapsed away; fade_sources are the `source`
// ids of the fading faces of the previous LoD.
TEST_F(ChainOutputs, ManifestTransitionDataMatchesTheMeshes) {
  const auto& levels = manifest_->at("levels");
  ASSERT_EQ(levels.size(), size_t(kLevels));
  for (int k = 0; k < kLevels; ++k) {
    const auto& L = levels[k];
    auto prev = k == 0 ? run_->out<Mesh>("geometry", "mesh") : run_->out<Mesh>(lod(k - 1, "macro_attr"), "mesh");
    auto cur = run_->out<Mesh>(lod(k, "macro_attr"), "mesh");
    EXPECT_EQ(L.at("lod").get<int>(), k);
    EXPECT_DOUBLE_EQ(L.at("resolution").get<double>(), r(k));
    EXPECT_EQ(L.at("mesh").at("triangles").get<size_t>(), cur->faceCount());
    EXPECT_EQ(L.at("mesh").at("vertices").get<size_t>(), cur->vertexCount());
    EXPECT_EQ(L.at("voxels").at("count").get<size_t>(), size_t(gridOf(readVdb(k), "density")->activeVoxelCount()));
    EXPECT_EQ(L.at("voxels").at("bytes_on_disk").get<size_t>(), fs::file_size(chain_->out + "/lod" + std::to_string(k) + ".vdb"));
    EXPECT_EQ(L.at("mesh").at("bytes_on_disk").get<size_t>(), fs::file_size(chain_->out + "/lod" + std::to_string(k) + ".ply"));
    const auto& tr = L.at("transition");
    const auto vmap = tr.at("vertex_map").get<std::vector<int>>();
    const auto parents = tr.at("parent_faces").get<std::vector<int>>();
    const auto fade = tr.at("fade_faces").get<std::vector<int>>();
    const auto fadeSrc = tr.at("fade_sources").get<std::vector<int>>();
    ASSERT_EQ(vmap.size(), prev->vertexCount());
    ASSERT_EQ(parents.size(), cur->faceCount());
    ASSERT_EQ(fadeSrc.size(), fade.size());
    std::vector<int> role(prev->faceCount(), 0);  // 1 parent, 2 fading
    for (size_t f = 0; f < parents.size(); ++f) {
      ASSERT_GE(parents[f], 0);
      ASSERT_LT(size_t(parents[f]), prev->faceCount());
      EXPECT_EQ(role[parents[f]], 0) << "face used twice";
      role[parents[f]] = 1;
      std::multiset<int> child, mapped;
      for (auto v : cur->om().fv_range(TriMesh::FaceHandle(int(f)))) child.insert(v.idx());
      for (auto v : prev->om().fv_range(TriMesh::FaceHandle(parents[f]))) mapped.insert(vmap[v.idx()]);
      ASSERT_EQ(child, mapped) << "lod" << k << " face " << f;
      // The child descends from its parent: same input face.
      EXPECT_EQ(cur->source[TriMesh::FaceHandle(int(f))], prev->source[TriMesh::FaceHandle(parents[f])]);
    }
    for (size_t i = 0; i < fade.size(); ++i) {
      EXPECT_EQ(role[fade[i]], 0) << "a fading face is also a parent";
      role[fade[i]] = 2;
      EXPECT_EQ(fadeSrc[i], prev->source[TriMesh::FaceHandle(fade[i])]);
    }
    // A vertex mapped to -1 belongs to fading faces only (no parent face uses it); every vertex of LoD k is the
    // image of some previous-LoD vertex.
    std::vector<char> usedByParent(prev->vertexCount(), 0), usedByFade(prev->vertexCount(), 0), image(cur->vertexCount(), 0);
    for (int p : parents)
      for (auto v : prev->om().fv_range(TriMesh::FaceHandle(p))) usedByParent[v.idx()] = 1;
    for (int f : fade)
      for (auto v : prev->om().fv_range(TriMesh::FaceHandle(f))) usedByFade[v.idx()] = 1;
    size_t minusOne = 0;
    for (size_t v = 0; v < vmap.size(); ++v) {
      if (vmap[v] >= 0) {
        ASSERT_LT(size_t(vmap[v]), cur->vertexCount());
        image[vmap[v]] = 1;
        continue;
      }
      ++minusOne;
      EXPECT_FALSE(usedByParent[v]) << "vertex " << v;
      EXPECT_TRUE(usedByFade[v]) << "vertex " << v;
    }
    for (size_t v = 0; v < image.size(); ++v) EXPECT_TRUE(image[v]) << "LoD vertex " << v << " has no preimage";
    EXPECT_EQ(tr.at("fading_only_vertices").get<size_t>(), minusOne);
    EXPECT_EQ(tr.at("fading_faces").get<size_t>(), fade.size());
    // Compact accounting (Fig. 12): 16 bytes per voxel + 3 index bytes (grids up to 256^3 here).
    EXPECT_EQ(L.at("voxels").at("compact_bytes").get<size_t>(), L.at("voxels").at("count").get<size_t>() * 19);
    EXPECT_EQ(L.at("mesh").at("compact_bytes").get<size_t>(), 12 * cur->vertexCount() + 28 * cur->faceCount());
  }
  EXPECT_EQ(manifest_->at("timings"), "run.json");
  EXPECT_EQ(manifest_->at("color_space"), "lin_rec709");
  // Input hashes cover the mesh, its MTL and both textures.
  std::set<std::string> roles;
  for (auto& h : manifest_->at("input").at("hashes")) {
    roles.insert(h.at("role").get<std::string>());
    EXPECT_EQ(h.at("xxh3_128").get<std::string>(), hashFile(h.at("path").get<std::string>()).hex());
  }
  EXPECT_EQ(roles, (std::set<std::string>{"mesh", "mesh_dependency", "texture"}));
}

TEST_F(ChainOutputs, ManifestValidatesAgainstTheSchema) {
  Json schemaDoc = Json::parse(slurp(std::string(LODGRAPH_SOURCE_DIR) + "/schemas/manifest.schema.json"));
  valijson::Schema schema;
  valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
  valijson::adapters::NlohmannJsonAdapter sa(schemaDoc);
  parser.populateSchema(sa, schema);
  valijson::Validator validator;
  auto errors = [&](const Json& doc) {
    valijson::adapters::NlohmannJsonAdapter da(doc);
    valijson::ValidationResults results;
    std::string all;
    if (!validator.validate(schema, da, &results)) {
      valijson::ValidationResults::Error err;
      while (results.popError(err)) {
        std::string ctx;
        for (auto& c : err.context) ctx += c;
        all += ctx + ": " + err.description + "\n";
      }
      if (all.empty()) all = "invalid";
    }
    return all;
  };
  EXPECT_EQ(errors(*manifest_), "");
  // The schema can fail: a manifest with a level lacking its voxel count, or a negative vertex map entry < -1.
  Json bad = *manifest_;
  bad["levels"][1]["voxels"].erase("count");
  EXPECT_NE(errors(bad), "");
  bad = *manifest_;
  bad["levels"][0]["transition"]["vertex_map"][0] = -2;
  EXPECT_NE(errors(bad), "");
}

// ExportObj: the OBJ has the LoD's vertices and faces in order, one material per quantized albedo; exactly the
// alpha-mapped faces carry UVs (their cut-outs), and the manifest counts them.
TEST_F(ChainOutputs, ObjMatchesTheLodMesh) {
  for (int k = 0; k < kLevels; ++k) {
    auto cur = run_->out<Mesh>(lod(k, "macro_attr"), "mesh");
    std::istringstream obj(slurp(chain_->out + "/lod" + std::to_string(k) + ".obj"));
    std::string mtl = slurp(chain_->out + "/lod" + std::to_string(k) + ".mtl");
    std::string line;
    size_t v = 0, f = 0, cutouts = 0;
    std::set<std::string> used;
    while (std::getline(obj, line)) {
      std::istringstream ls(line);
      std::string tag;
      ls >> tag;
      if (tag == "v") {
        double x, y, z;
        ls >> x >> y >> z;
        auto p = cur->om().point(TriMesh::VertexHandle(int(v++)));
        EXPECT_NEAR(x, p[0], 1e-6 * (1 + std::abs(p[0])));
        EXPECT_NEAR(z, p[2], 1e-6 * (1 + std::abs(p[2])));
      } else if (tag == "f") {
        std::vector<int> a;
        bool withVt = false;
        for (std::string tok; ls >> tok;) {  // v or v/vt
          a.push_back(std::stoi(tok.substr(0, tok.find('/'))));
          withVt = withVt || tok.find('/') != std::string::npos;
        }
        const int32_t mi = cur->material[TriMesh::FaceHandle(int(f))];
        const bool cutout = mi >= 0 && size_t(mi) < cur->materials.size() && !cur->materials[size_t(mi)].alphaMap.path.empty();
        EXPECT_EQ(withVt, cutout) << "face " << f << ": UVs exactly on the alpha-mapped faces";
        cutouts += cutout;
        std::vector<int> b;
        for (auto vh : cur->om().fv_range(TriMesh::FaceHandle(int(f)))) b.push_back(vh.idx() + 1);
        EXPECT_EQ(a, b);
        ++f;
      } else if (tag == "usemtl") {
        std::string m;
        ls >> m;
        used.insert(m);
        EXPECT_NE(mtl.find("newmtl " + m + "\n"), std::string::npos) << m;
      }
    }
    EXPECT_EQ(v, cur->vertexCount());
    EXPECT_EQ(f, cur->faceCount());
    EXPECT_GE(used.size(), 1u);
    EXPECT_EQ(size_t((*manifest_)["levels"][k]["mesh"]["cutout_triangles"]), cutouts) << "lod" << k;
  }
}
