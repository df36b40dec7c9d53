// Voxelize -> VoxelAggregate -> ExportVdb through the registered node types (paper Sec. 5), with a
// minimal ComputeContext (the engine is tested elsewhere).
#include <map>
#include <sstream>

#include <openvdb/io/Stream.h>

#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/node.hpp"
#include "test_support.hpp"
#include "voxel/voxel_hits.hpp"

using namespace lodgraph;

namespace {
struct NullLog : NodeLog {
  void info(const std::string&) override {}
  void warn(const std::string&) override {}
};
struct FakeCtx : ComputeContext {
  std::string id = "n";
  Json p;
  std::map<std::string, Value> in, out;
  Interrupter intr;
  NullLog lg;
  const std::string& nodeId() const override { return id; }
  const Json& params() const override { return p; }
  Value inputValue(const std::string& port) override { return in.count(port) ? in[port] : Value{}; }
  void setOutput(const std::string& port, Value v) override { out[port] = std::move(v); }
  Interrupter& interrupter() override { return intr; }
  NodeLog& log() override { return lg; }
  int threads() const override { return 2; }
};
// Params with defaults filled in, as the engine hands them to compute.
Json withDefaults(const NodeType& t, Json p) {
  for (auto& s : t.params)
    if (!p.contains(s.name) && !s.defaultValue.is_null()) p[s.name] = s.defaultValue;
  return p;
}
template <class T>
Value val(std::shared_ptr<const T> v) {
  return Value{ValueTypeRegistry::instance().find(typeid(T)), std::move(v)};
}

// Two perpendicular quads: a cross, every face its own id.
std::shared_ptr<Mesh> crossMesh() {
  auto m = std::make_shared<Mesh>();
  auto quad = [&](OpenMesh::Vec3d a, OpenMesh::Vec3d b, OpenMesh::Vec3d c, OpenMesh::Vec3d d) {
    auto va = m->editOm().add_vertex(a), vb = m->editOm().add_vertex(b), vc = m->editOm().add_vertex(c), vd = m->editOm().add_vertex(d);
    m->addTriangle(va, vb, vc);
    m->addTriangle(va, vc, vd);
  };
  quad({0, 0, 0.5}, {4, 0, 0.5}, {4, 4, 0.5}, {0, 4, 0.5});
  quad({2.2, 0, -1}, {2.2, 4, -1}, {2.2, 4, 3}, {2.2, 0, 3});
  m->colorSpace = "lin_rec709";
  for (auto f : m->om().faces()) {
    m->albedo[f] = {0.1f * (f.idx() + 1), 0.5f, 0.25f};
    m->sggx[f] = surfaceSggx(m->om().calc_face_normal(f), 0.2);
  }
  return m;
}
}  // namespace

TEST(VoxelNodes, ChainProducesVolumeStatsAndVdb) {
  const NodeType* vt = NodeRegistry::instance().find("Voxelize");
  const NodeType* at = NodeRegistry::instance().find("VoxelAggregate");
  const NodeType* et = NodeRegistry::instance().find("ExportVdb");
  ASSERT_TRUE(vt && at && et);
  auto mesh = crossMesh();
  auto cov = std::make_shared<FaceData>();
  cov->name = "coverage";
  cov->values = {1.f, 1.f, 0.3f, 0.3f};

  FakeCtx v;
  v.p = withDefaults(*vt, {{"voxel_size", 0.5}, {"rays", 64}});
  v.in["mesh"] = val<Mesh>(mesh);
  v.in["coverage"] = val<FaceData>(cov);
  vt->compute(v);
  auto hits = v.out.at("hits").as<VoxelHits>();
  ASSERT_GT(hits->voxelCount(), 50u);
  EXPECT_EQ(hits->faceCount, 4u);

  FakeCtx a;
  a.p = withDefaults(*at, {{"lod", 2}});
  a.in["hits"] = v.out.at("hits");
  a.in["mesh"] = val<Mesh>(mesh);
  at->compute(a);
  auto vol = a.out.at("volume").as<Volume>();
  auto stats = a.out.at("stats").as<Table>();
  EXPECT_EQ(vol->voxelCount(), hits->voxelCount());
  EXPECT_EQ(stats->data.at("voxels").get<size_t>(), hits->voxelCount());
  EXPECT_EQ(stats->data.at("compact_bytes").get<size_t>(), hits->voxelCount() * 19);  // 16 + 3 index bytes
  EXPECT_EQ(stats->data.at("rays").get<uint64_t>(), hits->raysCast);
  for (const char* g : {"density", "albedo", "color", "specular_albedo", "sggx_diag", "sggx_offdiag"})
    EXPECT_TRUE(vol->find(g)) << g;
  EXPECT_EQ(vol->metadata.at("lod").get<int>(), 2);
  EXPECT_EQ(vol->metadata.at("color_space").get<std::string>(), "lin_rec709");

  FakeCtx e;
  e.p = withDefaults(*et, {{"path", "out/lod2.vdb"}});
  e.in["volume"] = a.out.at("volume");
  et->compute(e);
  auto fs = e.out.at("files").as<FileSet>();
  ASSERT_EQ(fs->files.size(), 1u);
  EXPECT_EQ(fs->files[0].path, "out/lod2.vdb");
  EXPECT_EQ(stats->data.at("vdb_bytes").get<size_t>(), fs->files[0].bytes.size());
  // Same volume -> same bytes (the archive UUID is derived from the content).
  FakeCtx e2;
  e2.p = e.p;
  e2.in["volume"] = a.out.at("volume");
  et->compute(e2);
  EXPECT_TRUE(e2.out.at("files").as<FileSet>()->files[0].bytes == fs->files[0].bytes);
  std::istringstream is(fs->files[0].bytes, std::ios_base::binary);
  openvdb::io::Stream st(is);
  EXPECT_EQ(st.getGrids()->size(), 6u);

  // The record survives the value type's serialization (the on-disk cache).
  const ValueType* ht = ValueTypeRegistry::instance().find("VoxelHits");
  ASSERT_TRUE(ht);
  ByteWriter w;
  ht->serialize(hits.get(), w);
  ByteReader r(w.bytes());
  auto back = std::static_pointer_cast<const VoxelHits>(ht->deserialize(r));
  EXPECT_EQ(back->faces, hits->faces);
  EXPECT_EQ(back->coords, hits->coords);

  // faces = sub_resolution skips macro faces; faces = select needs the input.
  auto m2 = std::make_shared<Mesh>(*mesh);
  for (auto f : m2->om().faces()) m2->macro[f] = f.idx() < 2;
  FakeCtx s;
  s.p = withDefaults(*vt, {{"voxel_size", 0.5}, {"rays", 64}, {"faces", "sub_resolution"}});
  s.in["mesh"] = val<Mesh>(std::shared_ptr<const Mesh>(m2));
  vt->compute(s);
  auto sh = s.out.at("hits").as<VoxelHits>();
  ASSERT_GT(sh->voxelCount(), 0u);
  for (uint32_t f : sh->faces) EXPECT_GE(f, 2u);
  EXPECT_FALSE(sh->faces.empty());
  FakeCtx bad;
  bad.p = withDefaults(*vt, {{"voxel_size", 0.5}, {"faces", "select"}});
  bad.in["mesh"] = val<Mesh>(mesh);
  EXPECT_THROW(vt->compute(bad), InputError);
}

// The origin_sigma param reaches the ray sampler (issue #8): with the plain cube pdf (0) a voxel's rays
// reach at most 1.5 voxels (half a cube + the ray length) from its centre, with Algorithm 1's 0.6 up to
// 3.3; the record names a non-default σ (VDB metadata "sampling").
TEST(VoxelNodes, OriginSigmaSetsTheSupport) {
  const NodeType* vt = NodeRegistry::instance().find("Voxelize");
  ASSERT_TRUE(vt);
  auto mesh = crossMesh();
  auto zRange = [&](Json extra, std::string& sampling) {
    FakeCtx v;
    Json p = {{"voxel_size", 0.5}, {"rays", 256}, {"sampling", "sobol"}};
    if (extra.is_object()) p.update(extra);
    v.p = withDefaults(*vt, p);
    v.in["mesh"] = val<Mesh>(mesh);
    vt->compute(v);
    auto h = v.out.at("hits").as<VoxelHits>();
    sampling = h->sampling;
    int lo = 1 << 30, hi = -(1 << 30);
    for (auto& c : h->coords)
      if (c[0] <= 0) {  // > 3.3 voxels from the vertical quad (x = 2.2): only the plane z = 0.5 (index 1.0) is seen
        lo = std::min(lo, c[2]);
        hi = std::max(hi, c[2]);
      }
    return std::make_pair(lo, hi);
  };
  std::string s0, s6;
  auto r0 = zRange({{"origin_sigma", 0.0}}, s0);
  auto r6 = zRange({}, s6);
  EXPECT_GE(r0.first, -1);  // |k + 1/2 - 1| <= 1.5
  EXPECT_LE(r0.second, 2);
  EXPECT_LT(r6.first, -1);  // the Gaussian reaches further (3.3 voxels: layers -2 and 3 are reachable)
  EXPECT_GT(r6.second - r6.first, r0.second - r0.first);
  EXPECT_EQ(s0, "sobol origin_sigma=0");
  EXPECT_EQ(s6, "sobol");
}
