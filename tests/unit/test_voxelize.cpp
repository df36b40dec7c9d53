// Voxelization by ray casting (paper Sec. 5.2, 5.3, Algorithm 1, Fig. 11): aliasing, expected Pocc
// profile, alpha coverage, determinism, VDB round trip, replay.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <openvdb/io/Stream.h>
#include <tbb/global_control.h>

#include "io/ReadMesh.hpp"
#include "lodgraph/data/volume.hpp"
#include "test_support.hpp"
#include "voxel_scenes.hpp"
#include "voxel/ExportVdb.hpp"
#include "voxel/Voxelize.hpp"
#include "voxel/density_fit.hpp"
#include "voxel/ray_voxelizer.hpp"
#include "voxel/voxel_embree.hpp"

using namespace lodgraph;
using namespace lodgraph::voxel;

using lodgraph::test::expectedPoccPlane;
using lodgraph::test::totalMass;

namespace {

voxel::TriangleSoup plane(double x0, double x1, double y0, double y1, double z, float coverage = 1.f) {
  return lodgraph::test::planeSoup(x0, x1, y0, y1, z, coverage);
}

// oak_medium as read by ReadMesh, its voxelizer soup (all faces) and its bounding box's longest side.
struct OakScene {
  ReadMeshResult rm;
  TriangleSoup soup;
  double ext = 0;
};
OakScene loadOak(Interrupter& intr) {
  OakScene o{readMeshFile(test::assetPath("oak_medium/oak_medium.obj"), io::BuildOptions{}, intr), {}, 0};
  o.soup = buildVoxelSoup(o.rm.mesh, VoxelFaceSelection::All, nullptr, nullptr);
  auto [lo, hi] = o.rm.mesh.bounds();
  o.ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  return o;
}




struct Stat {
  double mean = 0, relStd = 0, relRange = 0;
};
Stat stats(const std::vector<double>& x) {
  Stat s;
  double lo = 1e300, hi = -1e300;
  for (double v : x) {
    s.mean += v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  s.mean /= x.size();
  double var = 0;
  for (double v : x) var += (v - s.mean) * (v - s.mean);
  s.relStd = std::sqrt(var / (x.size() - 1)) / s.mean;
  s.relRange = (hi - lo) / s.mean;
  return s;
}

}  // namespace

TEST(Voxelize, CandidateSupportIsConservative) {
  // A tiny triangle: every voxel with a possible hit must be a candidate. Check against brute force:
  // voxels whose support box (centre ± (0.5 + 1.8 + 1) r) contains the triangle's centroid.
  TriangleSoup s = plane(0.40, 0.45, 0.40, 0.45, 0.42);
  Interrupter intr;
  auto cand = candidateVoxels(s, 1.0, {0, 0, 0}, Sampling::Random, intr);
  for (int x = -6; x <= 6; ++x)
    for (int y = -6; y <= 6; ++y)
      for (int z = -6; z <= 6; ++z) {
        bool reach = std::abs(x + 0.5 - 0.42) <= 3.3 && std::abs(y + 0.5 - 0.42) <= 3.3 && std::abs(z + 0.5 - 0.42) <= 3.3;
        bool in = std::binary_search(cand.begin(), cand.end(), std::array<int32_t, 3>{x, y, z});
        if (reach) EXPECT_TRUE(in) << x << " " << y << " " << z;
      }
  EXPECT_EQ(cand.size(), 7u * 7u * 7u);  // sparse: exactly the 3-voxel dilation of one cell
  // Empirically, on a larger square in the same cell: rays cast from every voxel of the 13^3 box (not only the
  // candidates) hit it only from candidates, and from voxels up to two cells away (the support is that wide).
  s = plane(0.05, 0.95, 0.05, 0.95, 0.42);
  cand = candidateVoxels(s, 1.0, {0, 0, 0}, Sampling::Random, intr);
  VoxelizeParams p;
  p.voxelSize = 1.0;
  p.rays = 4000;
  std::vector<std::array<int32_t, 3>> all;
  for (int x = -6; x <= 6; ++x)
    for (int y = -6; y <= 6; ++y)
      for (int z = -6; z <= 6; ++z) all.push_back({x, y, z});
  std::sort(all.begin(), all.end());
  VoxelScene scene(s);
  auto h = castVoxels(scene, s, all, p, intr);
  ASSERT_GT(h.voxelCount(), 20u);
  int far = 0;
  for (auto& c : h.coords) {
    EXPECT_TRUE(std::binary_search(cand.begin(), cand.end(), c)) << c[0] << " " << c[1] << " " << c[2];
    far = std::max({far, int(std::abs(c[0])), int(std::abs(c[1])), int(std::abs(c[2]))});
  }
  EXPECT_GE(far, 2);
}

TEST(Voxelize, ObjectSpaceAliasingFig11) {
  // A thin plane translated by sub-voxel offsets in 16 steps: the total optical mass Σ Pocc is
  // constant in expectation with Algorithm 1 (= area/2 for r = 1, from Σ_i D_i = const); the naive
  // cube voxelization varies with the offset.
  const int R = 400;
  std::vector<double> ours, naive;
  Interrupter intr;
  for (int k = 0; k < 16; ++k) {
    double z = 0.3 + k / 16.0;
    auto s = plane(0, 16, 0, 16, z);
    VoxelizeParams p;
    p.voxelSize = 1.0;
    p.rays = R;
    p.seed = 11;
    ours.push_back(totalMass(voxelize(s, p, intr)));
    p.sampling = Sampling::Naive;
    naive.push_back(totalMass(voxelize(s, p, intr)));
  }
  Stat a = stats(ours), b = stats(naive);
  std::printf("aliasing: ours mean %.3f relstd %.4f range %.4f | naive mean %.3f relstd %.4f range %.4f\n", a.mean,
              a.relStd, a.relRange, b.mean, b.relStd, b.relRange);
  EXPECT_NEAR(a.mean / 128.0, 1.0, 0.01);  // area / 2
  EXPECT_LT(a.relStd, 0.01);
  EXPECT_LT(a.relRange, 0.03);  // Monte-Carlo noise (rel. sd ~0.45% at 400 rays) bounds the range
  EXPECT_GT(b.relStd, 4 * a.relStd);
  // The expected (noise-free) mass of Algorithm 1 per column is exactly constant in the offset.
  std::vector<double> em;
  for (int k = 0; k < 16; ++k) {
    double m = 0;
    for (int i = -6; i <= 6; ++i) m += expectedPoccPlane(k / 16.0 + i);
    em.push_back(m);
  }
  Stat e = stats(em);
  EXPECT_NEAR(e.mean, 0.5, 1e-4);
  EXPECT_LT(e.relRange, 1e-4);
}

TEST(Voxelize, OpaquePlaneProfileMatchesExpectation) {
  const int R = 400;
  const double zp = 0.3;  // plane height; voxel k's centre is at k + 0.5
  auto s = plane(0, 16, 0, 16, zp);
  VoxelizeParams p;
  p.voxelSize = 1.0;
  p.rays = R;
  p.seed = 3;
  Interrupter intr;
  auto h = voxelize(s, p, intr);
  std::map<int, std::pair<double, int>> layer;  // z -> (Σ Pocc, voxels) over the central 4x4 columns
  for (size_t v = 0; v < h.voxelCount(); ++v) {
    auto c = h.coords[v];
    if (c[0] < 6 || c[0] > 9 || c[1] < 6 || c[1] > 9) continue;
    layer[c[2]].first += double(h.hits[v]) / h.rays[v];
  }
  int checked = 0;
  for (int z = -4; z <= 4; ++z) {
    double e = expectedPoccPlane(zp - (z + 0.5));
    double m = layer.count(z) ? layer[z].first / 16.0 : 0.0;
    double sd = std::sqrt(std::max(e * (1 - e), 1e-6) / (16.0 * R));
    EXPECT_NEAR(m, e, 4 * sd + 1e-3) << "layer z=" << z;
    std::printf("plane profile z=%d: measured %.4f expected %.4f\n", z, m, e);
    if (e > 0.001) ++checked;
  }
  EXPECT_GE(checked, 5);
  // Beyond the support nothing can be hit.
  for (auto& c : h.coords) EXPECT_TRUE(c[2] >= -4 && c[2] <= 3) << c[2];
}

TEST(Voxelize, AlphaCoverageGivesPartialOcclusion) {
  const int R = 400;
  Interrupter intr;
  VoxelizeParams p;
  p.voxelSize = 1.0;
  p.rays = R;
  p.seed = 5;
  double opaque = totalMass(voxelize(plane(0, 16, 0, 16, 0.4, 1.f), p, intr));
  double half = totalMass(voxelize(plane(0, 16, 0, 16, 0.4, 0.5f), p, intr));
  double leaf30 = totalMass(voxelize(plane(0, 16, 0, 16, 0.4, 0.3f), p, intr));
  double none = totalMass(voxelize(plane(0, 16, 0, 16, 0.4, 0.f), p, intr));
  std::printf("alpha: opaque %.3f  0.5 -> ratio %.4f  0.3 -> ratio %.4f\n", opaque, half / opaque, leaf30 / opaque);
  EXPECT_NEAR(half / opaque, 0.5, 0.03);
  EXPECT_NEAR(leaf30 / opaque, 0.3, 0.03);
  EXPECT_EQ(none, 0.0);
  // Two stacked 50% layers 0.2 r apart: independent per-face decisions occlude 1 − 0.5² of the rays
  // that cross both. Compare against the same geometry with the layers merged into one opaque face set.
  TriangleSoup two = plane(0, 16, 0, 16, 0.4, 0.5f);
  TriangleSoup b = plane(0, 16, 0, 16, 0.6, 0.5f);
  for (auto& t : b.triangles)
    for (auto& v : t) v += 4;
  two.positions.insert(two.positions.end(), b.positions.begin(), b.positions.end());
  two.triangles.insert(two.triangles.end(), b.triangles.begin(), b.triangles.end());
  two.faceIds = {0, 1, 2, 3};
  two.coverage = {0.5f, 0.5f, 0.5f, 0.5f};
  two.faceCount = 4;
  double m2 = totalMass(voxelize(two, p, intr));
  EXPECT_GT(m2, 1.3 * half);  // more than one layer, less than two opaque
  EXPECT_LT(m2, 2.0 * half);
  // Closed form from the same geometry made opaque: with M_a, M_b the single opaque layers' masses and M_ab the
  // two opaque layers', the rays crossing both weigh M_a + M_b - M_ab. Independent decisions (one per face and
  // ray) occlude half of the rays crossing one layer and 3/4 of those crossing both:
  //   m2 = (M_a + M_b) / 2 - (M_a + M_b - M_ab) / 4,
  // one decision per ray (the faces' decisions correlated) would give M_ab / 2 instead.
  const double mb = totalMass(voxelize(plane(0, 16, 0, 16, 0.6, 1.f), p, intr));
  two.coverage = {1.f, 1.f, 1.f, 1.f};
  const double mab = totalMass(voxelize(two, p, intr));
  const double independent = 0.5 * (opaque + mb) - 0.25 * (opaque + mb - mab), correlated = 0.5 * mab;
  std::printf("two 50%% layers: measured %.3f, independent %.3f, correlated %.3f\n", m2, independent, correlated);
  ASSERT_GT(std::abs(independent - correlated), 0.1 * independent);  // the check below can tell them apart
  EXPECT_NEAR(m2, independent, 0.03 * independent);
}

TEST(Voxelize, TraceModesAndAttributeSubset) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  OakScene oak = loadOak(intr);
  auto& rm = oak.rm;
  auto& soup = oak.soup;
  const double ext = oak.ext;
  VoxelizeParams p;
  p.voxelSize = ext / 24;
  p.rays = 64;
  p.trace = TraceMode::Intersect;
  auto a = voxelize(soup, p, intr);
  p.trace = TraceMode::Packet16;
  auto pk = voxelize(soup, p, intr);
  p.trace = TraceMode::OccludedThenIntersect;
  auto b = voxelize(soup, p, intr);
  ByteWriter wa, wb, wp;
  serializeVoxelHits(a, wa);
  serializeVoxelHits(b, wb);
  serializeVoxelHits(pk, wp);
  EXPECT_TRUE(wa.bytes() == wb.bytes()) << "occlusion + closest hit must equal closest hit for every ray";
  EXPECT_TRUE(wa.bytes() == wp.bytes()) << "16-ray packets must equal single rays";
  ASSERT_GT(a.voxelCount(), 100u);
  // attribute_hits = 8: same rays, so the subset histogram is the first-8-hits sub-multiset of the full
  // one; given a voxel's hits, the first 8 are a uniformly random subset (rays are i.i.d.), so the
  // subset mean of any face attribute is unbiased. Check with the attribute "face id is even".
  p.attributeHits = 8;
  auto c = voxelize(soup, p, intr);
  ASSERT_EQ(c.voxelCount(), b.voxelCount());
  double sumDiff = 0, sumVar = 0;
  for (size_t v = 0; v < b.voxelCount(); ++v) {
    EXPECT_EQ(c.hits[v], b.hits[v]);
    uint32_t n = 0;
    double fullEven = 0, subEven = 0, fullN = 0;
    for (uint32_t k = c.begin[v]; k < c.begin[v + 1]; ++k) {
      n += c.counts[k];
      subEven += (c.faces[k] % 2 == 0) * c.counts[k];
      // sub-multiset
      auto it = std::lower_bound(b.faces.begin() + b.begin[v], b.faces.begin() + b.begin[v + 1], c.faces[k]);
      ASSERT_TRUE(it != b.faces.begin() + b.begin[v + 1] && *it == c.faces[k]);
      EXPECT_LE(c.counts[k], b.counts[it - b.faces.begin()]);
    }
    for (uint32_t k = b.begin[v]; k < b.begin[v + 1]; ++k) {
      fullN += b.counts[k];
      fullEven += (b.faces[k] % 2 == 0) * b.counts[k];
    }
    EXPECT_EQ(n, std::min<uint32_t>(8, b.hits[v]));
    double pf = fullEven / fullN;
    sumDiff += subEven / n - pf;
    // variance of a without-replacement sample mean
    if (fullN > 1) sumVar += pf * (1 - pf) / n * (fullN - n) / (fullN - 1);
  }
  EXPECT_LT(std::abs(sumDiff), 4 * std::sqrt(sumVar) + 1e-9) << "subset attribute mean is biased";
}

TEST(Voxelize, DeterministicForThreadCountsAndReruns) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  OakScene oak = loadOak(intr);
  auto& rm = oak.rm;
  auto& soup = oak.soup;
  const double ext = oak.ext;
  VoxelizeParams p;
  p.voxelSize = ext / 32;
  p.rays = 48;
  p.seed = 99;
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    auto h = voxelize(soup, p, intr);
    ByteWriter w;
    serializeVoxelHits(h, w);
    return w.take();
  };
  std::string one = run(1), two = run(2), again = run(2);
  EXPECT_EQ(one, two);
  EXPECT_EQ(two, again);
  // Round trip of the record.
  ByteReader r(two);
  auto back = deserializeVoxelHits(r);
  ByteWriter w2;
  serializeVoxelHits(*back, w2);
  EXPECT_EQ(w2.bytes(), two);
  // A different seed gives a different record.
  p.seed = 100;
  EXPECT_NE(run(2), two);
  // Corrupt data is rejected.
  std::string bad = two;
  bad.resize(bad.size() - 3);
  ByteReader rb(bad);
  EXPECT_THROW(deserializeVoxelHits(rb), std::runtime_error);
}

namespace {
// oak_medium with uniform albedo and per-face SGGX, voxelized at 1/20 of its extent with 64 rays.
struct OakHits {
  Mesh mesh;
  VoxelizeParams params;
  VoxelHits hits;
};
OakHits voxelizedOak(Interrupter& intr) {
  OakHits o;
  o.mesh = readMeshFile(test::assetPath("oak_medium/oak_medium.obj"), io::BuildOptions{}, intr).mesh;
  Mesh& mesh = o.mesh;
  auto [lo, hi] = mesh.bounds();
  double ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  for (auto f : mesh.om().faces()) {
    mesh.albedo[f] = {0.2f, 0.5f, 0.1f};
    mesh.sggx[f] = surfaceSggx(mesh.om().calc_face_normal(f), 0.3);
  }
  o.params.voxelSize = ext / 20;
  o.params.rays = 64;
  o.hits = voxelize(buildVoxelSoup(mesh, VoxelFaceSelection::All, nullptr, nullptr), o.params, intr);
  return o;
}
}  // namespace

TEST(Voxelize, ReplayEqualsFreshVoxelizationAndVdbRoundTrip) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  OakHits oak = voxelizedOak(intr);
  Mesh& mesh = oak.mesh;
  VoxelizeParams& p = oak.params;
  VoxelHits& hits = oak.hits;
  // Texture edit: new albedo on every other face.
  Mesh edited = mesh;
  for (auto f : edited.om().faces())
    if (f.idx() % 2) edited.albedo[f] = {0.9f, 0.1f, 0.3f};
  AggregateParams ap;
  auto replay = aggregateHits(hits, FaceAttributes::fromMesh(edited), ap, intr);
  auto freshHits = voxelize(buildVoxelSoup(edited, VoxelFaceSelection::All, nullptr, nullptr), p, intr);
  auto fresh = aggregateHits(freshHits, FaceAttributes::fromMesh(edited), ap, intr);
  int res = 20;
  std::string vr = volumeToVdbBytes(*buildVolume(hits, replay, ap, "lin_rec709", res));
  std::string vf = volumeToVdbBytes(*buildVolume(freshHits, fresh, ap, "lin_rec709", res));
  EXPECT_TRUE(vr == vf) << "replayed and fresh .vdb bytes differ";
  // The edit changed the albedo of some voxels (the replay is not a no-op).
  auto orig = aggregateHits(hits, FaceAttributes::fromMesh(mesh), ap, intr);
  size_t changed = 0;
  for (size_t v = 0; v < orig.size(); ++v) changed += orig[v].albedo != replay[v].albedo;
  EXPECT_GT(changed, orig.size() / 2);
  // Mean albedo of a voxel is the hit-weighted face average: check one voxel by hand.
  {
    size_t v = hits.voxelCount() / 2;
    double num = 0, den = 0;
    for (uint32_t k = hits.begin[v]; k < hits.begin[v + 1]; ++k) {
      num += hits.counts[k] * double(hits.faces[k] % 2 ? 0.9f : 0.2f);
      den += hits.counts[k];
    }
    EXPECT_NEAR(replay[v].albedo[0], num / den, 1e-12);
  }

  // VDB round trip: write bytes, read back with OpenVDB, compare grids, transform, metadata.
  auto vol = buildVolume(hits, replay, ap, "lin_rec709", res);
  std::istringstream is(vr, std::ios_base::binary);
  openvdb::io::Stream st(is);
  auto grids = st.getGrids();
  ASSERT_TRUE(grids);
  ASSERT_EQ(grids->size(), vol->grids.size());
  auto meta = st.getMetadata();
  EXPECT_EQ(meta->metaValue<std::string>("color_space"), "lin_rec709");
  EXPECT_EQ(meta->metaValue<int64_t>("rays_per_voxel"), 64);
  for (auto& g : *grids) {
    auto orig = vol->find(g->getName());
    ASSERT_TRUE(orig) << g->getName();
    EXPECT_EQ(g->activeVoxelCount(), hits.voxelCount());
    EXPECT_TRUE(g->transform() == orig->transform());
  }
  auto dg = openvdb::gridPtrCast<openvdb::FloatGrid>(openvdb::findGridByName(*grids, "density"));
  ASSERT_TRUE(dg);
  EXPECT_EQ(dg->getGridClass(), openvdb::GRID_FOG_VOLUME);
  auto ag = openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "albedo"));
  ASSERT_TRUE(ag);
  auto da = dg->getConstAccessor();
  auto aa = ag->getConstAccessor();
  for (size_t v = 0; v < replay.size(); ++v) {
    openvdb::Coord c(replay[v].coord[0], replay[v].coord[1], replay[v].coord[2]);
    EXPECT_EQ(da.getValue(c), float(replay[v].fit.density));
    EXPECT_EQ(aa.getValue(c)[1], float(replay[v].albedo[1]));
    EXPECT_GT(da.getValue(c), 0.f);
  }
  // Voxel centres are at origin + (i + 1/2) r.
  auto w = dg->transform().indexToWorld(openvdb::Coord(3, -2, 5));
  EXPECT_NEAR(w[0], 3.5 * p.voxelSize, 1e-9);
  EXPECT_NEAR(w[1], -1.5 * p.voxelSize, 1e-9);
  // vdb_print loads the file.
  test::TempDir tmp;
  std::string path = tmp / "lod0.vdb";
  {
    FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_TRUE(f);
    std::fwrite(vr.data(), 1, vr.size(), f);
    std::fclose(f);
  }
  std::string cmd = "vdb_print -l " + path + " > " + (tmp / "out.txt") + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(tmp / "out.txt");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("density"), std::string::npos) << text;
  EXPECT_NE(text.find("sggx_offdiag"), std::string::npos) << text;
}

// The written grids hold the input's SGGX in Mitsuba 3's order: a plane of normal n = (1, 2, 3)/sqrt(14) whose
// faces all carry S = n n^T (largest eigenvalue 1) gives, in every voxel read back from the .vdb bytes,
// sggx_diag = (Sxx, Syy, Szz) = (1, 4, 9)/14 and sggx_offdiag = (Sxy, Sxz, Syz) = (2, 3, 6)/14 (a swap of any
// two coefficients, in the fit or in the grid layout, moves a value off its closed form).
TEST(Voxelize, VdbSggxGridsHoldTheFacesSggxInMitsubaOrder) {
  using Vec3d = OpenMesh::Vec3d;
  Interrupter intr;
  const Vec3d n = Vec3d(1, 2, 3) / std::sqrt(14.0);
  Vec3d t = OpenMesh::cross(n, Vec3d(0, 0, 1));
  t.normalize();
  const Vec3d b = OpenMesh::cross(n, t);
  Mesh m;
  std::vector<TriMesh::VertexHandle> vh;
  for (auto [u, v] : {std::pair{-3.0, -3.0}, std::pair{3.0, -3.0}, std::pair{3.0, 3.0}, std::pair{-3.0, 3.0}})
    vh.push_back(m.editOm().add_vertex(t * u + b * v + Vec3d(0.3, 0.2, 0.1)));
  m.addTriangle(vh[0], vh[1], vh[2]), m.addTriangle(vh[0], vh[2], vh[3]);
  const Sggx S{float(1 / 14.0), float(4 / 14.0), float(9 / 14.0), float(2 / 14.0), float(3 / 14.0), float(6 / 14.0)};
  for (auto f : m.om().faces()) {
    m.sggx[f] = S;
    ASSERT_GT(OpenMesh::dot(m.om().calc_face_normal(f), n), 0.999);
  }
  VoxelizeParams p;
  p.voxelSize = 0.5;
  p.rays = 64;
  auto hits = voxelize(buildVoxelSoup(m, VoxelFaceSelection::All, nullptr, nullptr), p, intr);
  ASSERT_GT(hits.voxelCount(), 50u);
  AggregateParams ap;
  auto attrs = aggregateHits(hits, FaceAttributes::fromMesh(m), ap, intr);
  const std::string bytes = volumeToVdbBytes(*buildVolume(hits, attrs, ap, "lin_rec709", 12));
  std::istringstream is(bytes, std::ios_base::binary);
  openvdb::io::Stream st(is);
  auto grids = st.getGrids();
  auto dg = openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "sggx_diag"));
  auto og = openvdb::gridPtrCast<openvdb::Vec3SGrid>(openvdb::findGridByName(*grids, "sggx_offdiag"));
  ASSERT_TRUE(dg && og);
  size_t checked = 0;
  for (auto it = dg->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3s d = *it, o = og->getConstAccessor().getValue(it.getCoord());
    for (int c = 0; c < 3; ++c) {
      ASSERT_NEAR(d[c], S[c], 1e-5) << "sggx_diag " << c << " at " << it.getCoord();
      ASSERT_NEAR(o[c], S[3 + c], 1e-5) << "sggx_offdiag " << c << " at " << it.getCoord();
    }
    ++checked;
  }
  EXPECT_EQ(checked, hits.voxelCount());
}

// Single-precision positions far from the origin: refused (InputError naming the limit) once the float spacing
// there exceeds 1/64 voxel (|x| > 2^17 r), accepted below it; a far grid origin alone is no problem (ray origins
// are computed near the geometry).
TEST(Voxelize, RefusesCoordinatesBeyondFloatPrecision) {
  Interrupter intr;
  VoxelizeParams p;
  p.voxelSize = 0.01;
  p.rays = 4;
  auto moved = [](double dx) {
    auto s = plane(0, 0.1, 0, 0.1, 0.005);
    for (auto& q : s.positions) q[0] = float(q[0] + dx);
    return s;
  };
  EXPECT_GT(voxelize(moved(1000.0), p, intr).voxelCount(), 0u);  // 1000 < 2^17 x 0.01 = 1310.72
  try {
    voxelize(moved(1e5), p, intr);
    ADD_FAILURE() << "no error at x = 1e5, r = 0.01";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("limit 1/64"), std::string::npos) << e.what();
  }
  p.origin = {5e4 + 0.003, 0, 0};
  const auto far = voxelize(moved(0.0), p, intr);
  p.origin = {0.003, 0, 0};
  const auto near = voxelize(moved(0.0), p, intr);
  EXPECT_GT(near.voxelCount(), 0u);  // other voxel coordinates (other ray streams), the same support
  EXPECT_NEAR(double(far.voxelCount()), double(near.voxelCount()), 0.1 * double(near.voxelCount()));
}

TEST(Voxelize, BadInputThrows) {
  Interrupter intr;
  VoxelizeParams p;
  p.voxelSize = 0;
  EXPECT_THROW(voxelize(plane(0, 1, 0, 1, 0), p, intr), ParamError);
  p.voxelSize = 1;
  auto s = plane(0, 1, 0, 1, 0);
  s.positions[0][0] = std::nanf("");
  EXPECT_THROW(voxelize(s, p, intr), InputError);
  s = plane(0, 1, 0, 1, 0);
  s.triangles[0][1] = 17;
  EXPECT_THROW(voxelize(s, p, intr), InputError);
  Mesh m;
  auto v0 = m.editOm().add_vertex({0, 0, 0}), v1 = m.editOm().add_vertex({1, 0, 0}), v2 = m.editOm().add_vertex({0, 1, 0});
  m.addTriangle(v0, v1, v2);
  FaceData cov;
  cov.name = "coverage";
  cov.values = {1.5f};
  EXPECT_THROW(buildVoxelSoup(m, VoxelFaceSelection::All, &cov, nullptr), InputError);
  cov.values = {0.5f, 0.5f};
  EXPECT_THROW(buildVoxelSoup(m, VoxelFaceSelection::All, &cov, nullptr), InputError);
  EXPECT_THROW(buildVoxelSoup(m, VoxelFaceSelection::Select, nullptr, nullptr), InputError);
  m.macro[*m.om().faces().begin()] = 1;
  EXPECT_EQ(buildVoxelSoup(m, VoxelFaceSelection::SubResolution, nullptr, nullptr).triangles.size(), 0u);
  EXPECT_EQ(buildVoxelSoup(m, VoxelFaceSelection::All, nullptr, nullptr).triangles.size(), 1u);
}

// VoxelAggregate's per-block density-fit cache: the same bytes with or without it; an albedo-only
// edit re-uses every block; an SGGX change of one face re-fits exactly the blocks whose voxels saw it.
TEST(Voxelize, DensityFitCacheReusesExactlyTheUnchangedBlocks) {
  LODGRAPH_REQUIRE_SHARED("assets/oak_medium");
  Interrupter intr;
  OakHits oak = voxelizedOak(intr);
  Mesh& mesh = oak.mesh;
  VoxelizeParams& p = oak.params;
  VoxelHits& hits = oak.hits;
  AggregateParams ap;
  ap.fitBlock = 128;
  const size_t n = hits.voxelCount(), blocks = (n + ap.fitBlock - 1) / ap.fitBlock;
  ASSERT_GT(blocks, 4u);
  std::map<std::string, std::vector<uint8_t>> store;
  int made = 0;
  ItemCache cache = [&](const Hash128& k, const std::function<std::vector<uint8_t>()>& make) {
    auto it = store.find(k.hex());
    if (it != store.end()) return it->second;
    ++made;
    return store[k.hex()] = make();
  };
  auto same = [](const std::vector<VoxelAttributes>& a, const std::vector<VoxelAttributes>& b) {
    if (a.size() != b.size()) return false;
    for (size_t v = 0; v < a.size(); ++v)
      if (a[v].fit.density != b[v].fit.density || a[v].fit.iterations != b[v].fit.iterations || a[v].fit.S != b[v].fit.S ||
          a[v].albedo != b[v].albedo || a[v].pocc != b[v].pocc)
        return false;
    return true;
  };
  auto plain = aggregateHits(hits, FaceAttributes::fromMesh(mesh), ap, intr);
  auto cold = aggregateHits(hits, FaceAttributes::fromMesh(mesh), ap, intr, &cache);
  EXPECT_EQ(size_t(made), blocks);
  EXPECT_TRUE(same(plain, cold));
  // Albedo-only edit: every block loaded, result equal to an uncached aggregation of the edit.
  Mesh edited = mesh;
  for (auto f : edited.om().faces())
    if (f.idx() % 2) edited.albedo[f] = {0.9f, 0.1f, 0.3f};
  made = 0;
  auto warm = aggregateHits(hits, FaceAttributes::fromMesh(edited), ap, intr, &cache);
  EXPECT_EQ(made, 0);
  EXPECT_TRUE(same(warm, aggregateHits(hits, FaceAttributes::fromMesh(edited), ap, intr)));
  EXPECT_FALSE(same(warm, plain));  // the albedos did change
  // SGGX change on one face: exactly the blocks holding a voxel whose histogram has that face.
  const uint32_t face = hits.faces[hits.begin[n / 2]];
  std::set<size_t> touched;
  for (size_t v = 0; v < n; ++v)
    for (uint32_t k = hits.begin[v]; k < hits.begin[v + 1]; ++k)
      if (hits.faces[k] == face) touched.insert(v / ap.fitBlock);
  Mesh rough = edited;
  rough.sggx[OpenMesh::FaceHandle(int(face))] = surfaceSggx(OpenMesh::Vec3d(0, 0, 1), 0.9);
  made = 0;
  auto r = aggregateHits(hits, FaceAttributes::fromMesh(rough), ap, intr, &cache);
  EXPECT_EQ(size_t(made), touched.size());
  EXPECT_TRUE(same(r, aggregateHits(hits, FaceAttributes::fromMesh(rough), ap, intr)));
}

// Issue #8 (coverage bias growing with the level): the width of the voxelization's low-pass kernel in
// closed form. For an opaque plane, a ray of length l whose origin is at signed distance w from the plane
// (direction cosine μ uniform in [-1, 1]) hits it with probability (1 − |w|/l)/2 for |w| < l: a triangle
// of mass l/2 and variance l²/6. The origin offset along the normal is cube ⊗ N(0, σ) truncated at 3σ,
// variance 1/12 + c·σ² (c = 1 − 6φ(3)/(2Φ(3) − 1) for the truncation). So Σ_z Pocc = 1/2 for every σ
// (Sec. 5.3: artifact-free), and the Pocc profile across the plane has variance (1/12 + cσ² + 1/6) r²:
// 0.600 r² for Algorithm 1's σ = 0.6, 0.25 r² for the plain cube pdf. Averaging over 8 sub-voxel plane
// offsets turns the sum over voxel centres into the integral. Both samplers, σ in {0, 0.3, 0.6}.
TEST(Voxelize, PrefilterVarianceClosedForm) {
  const double phi3 = std::exp(-4.5) / std::sqrt(2 * M_PI), mass3 = std::erf(3 / std::sqrt(2.0));
  const double c = 1 - 6 * phi3 / mass3;
  for (Sampling sm : {Sampling::Random, Sampling::Sobol})
    for (double sigma : {0.0, 0.3, 0.6}) {
      double m0 = 0, m2 = 0;
      int columns = 0;
      for (int k = 0; k < 8; ++k) {
        const double zp = 0.0625 + k / 8.0;
        VoxelizeParams p;
        p.voxelSize = 1.0;
        p.rays = 256;
        p.seed = 11 + k;
        p.sampling = sm;
        p.originSigma = sigma;
        Interrupter intr;
        auto h = voxelize(plane(0, 16, 0, 16, zp), p, intr);
        double mk = 0;
        for (size_t v = 0; v < h.voxelCount(); ++v) {
          auto cc = h.coords[v];
          if (cc[0] < 5 || cc[0] > 10 || cc[1] < 5 || cc[1] > 10) continue;  // 6x6 columns away from the rim
          const double pocc = double(h.hits[v]) / h.rays[v], d = (cc[2] + 0.5) - zp;
          mk += pocc;
          m2 += pocc * d * d;
        }
        // Fig. 11 at every offset, not only on average: Σ Pocc does not depend on the plane's position.
        // (Binomial s.d. of the 36-column mean: ~0.007.)
        EXPECT_NEAR(mk / 36, 0.5, 0.03) << samplingName(sm) << " sigma " << sigma << " offset " << zp;
        m0 += mk;
        columns += 36;
      }
      const double mass = m0 / columns, var = m2 / m0, expected = 1.0 / 12 + c * sigma * sigma + 1.0 / 6;
      std::printf("%s sigma=%.1f: sum Pocc per column %.4f (1/2), profile variance %.4f (closed form %.4f)\n",
                  samplingName(sm), sigma, mass, var, expected);
      EXPECT_NEAR(mass, 0.5, 0.01) << samplingName(sm) << " sigma " << sigma;
      EXPECT_NEAR(var, expected, 0.03 * expected) << samplingName(sm) << " sigma " << sigma;
    }
}

TEST(Voxelize, OriginSigmaOutOfRangeIsAParamError) {
  VoxelizeParams p;
  p.voxelSize = 1.0;
  p.originSigma = -0.1;
  Interrupter intr;
  EXPECT_THROW(voxelize(plane(0, 1, 0, 1, 0.5), p, intr), ParamError);
  p.originSigma = 2.5;
  EXPECT_THROW(voxelize(plane(0, 1, 0, 1, 0.5), p, intr), ParamError);
}

// A non-default origin σ keeps the records independent of the thread count (the per-σ Sobol table is
// built once and shared).
TEST(Voxelize, OriginSigmaDeterministicForThreadCounts) {
  for (Sampling sm : {Sampling::Random, Sampling::Sobol}) {
    VoxelizeParams p;
    p.voxelSize = 0.25;
    p.rays = 32;
    p.seed = 5;
    p.sampling = sm;
    p.originSigma = 0.0;
    Interrupter intr;
    auto run = [&](int threads) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
      auto h = voxelize(plane(0, 4, 0, 3, 0.4), p, intr);
      ByteWriter w;
      serializeVoxelHits(h, w);
      return w.take();
    };
    const std::string one = run(1), two = run(2);
    EXPECT_EQ(one, two) << samplingName(sm);
    p.originSigma = 0.6;
    EXPECT_NE(run(2), two) << samplingName(sm);
  }
}
