// Benchmarks of the macro-surface simplification + pre-filtering (Loubet & Neyret 2017, Sec. 4.1/4.3).
// Goal: <= 5 us per collapse per core including pre-filtering, side by side with meshoptimizer's
// meshopt_simplify on the same mesh; replay >= 20x faster than the full simplification.
//
// Assets: oak_medium, spot (../shared/assets), oak_film (~280k triangles, LODGRAPH_BENCH_ASSETS or
// <source>/../bench_assets). Variants: "all_macro" (every face macro: pure speed case) and "classified"
// (macro flags from ClassifyMacroSurfaces at the same r; classification is not timed).
// r = `rel` x bounding-box diagonal.
#include <benchmark/benchmark.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <ctime>

#include <sys/resource.h>

#include "classify/MacroSurfaces.hpp"
#include "io/ReadMesh.hpp"
#include "lodgraph/bytes.hpp"
#include "lodgraph/hash.hpp"
#include "simplify/edge_collapse.hpp"
#include "icosphere.hpp"
#include "mesh_support.hpp"
#include "test_support.hpp"

#ifdef LODGRAPH_HAVE_MESHOPTIMIZER
#include <meshoptimizer.h>
#endif

using namespace lodgraph;
namespace S = lodgraph::simplify;

namespace {

// Minor page faults of the process so far.
long minorFaults() {
  rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_minflt;
}

// Wall-clock seconds (steady_clock: read from the vDSO, no system call).
double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Thread CPU time in seconds (the machine may be shared: wall time would mostly measure the others).
double cpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Icosphere, 7 midpoint subdivisions (327,680 triangles), radius 1: a closed, fully macro surface.
std::shared_ptr<Mesh> makeIcosphere(int levels) {
  std::vector<OpenMesh::Vec3d> pts;
  std::vector<std::array<int, 3>> tris;
  lodgraph::test::icosphere(levels, pts, tris);
  auto m = std::make_shared<Mesh>();
  std::vector<TriMesh::VertexHandle> vh;
  for (auto& p : pts) vh.push_back(m->editOm().add_vertex(p));
  for (auto& f : tris) m->addTriangle(vh[f[0]], vh[f[1]], vh[f[2]]);
  for (auto h : m->om().halfedges()) m->editOm().set_texcoord2D(h, {0.f, 0.f});  // defined bytes (BM_OutputHash)
  return m;
}

std::string assetFile(int which) {
  if (which == 0) return lodgraph::test::assetPath("oak_medium/oak_medium.obj");
  if (which == 1) return lodgraph::test::assetPath("spot/spot_triangulated.obj");
  return lodgraph::test::benchAssetPath("oak_film/oak_film.obj");
}
const char* assetName(int which) {
  return which == 0 ? "oak_medium" : which == 1 ? "spot" : which == 2 ? "oak_film" : "icosphere7";
}

struct Case {
  std::shared_ptr<Mesh> mesh;
  double r = 0;
  size_t macroFaces = 0;
};

// Cached per (asset, classified, rel) so that loading/classification is done once per run.
const Case* getCase(int which, bool classified, double rel, benchmark::State& state) {
  static std::map<std::tuple<int, bool, double>, std::unique_ptr<Case>> cache;
  auto key = std::make_tuple(which, classified, rel);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second.get();
  Interrupter intr;
  auto c = std::make_unique<Case>();
  if (which == 3) {
    c->mesh = makeIcosphere(7);
  } else {
    const std::string path = assetFile(which);
    if (!std::filesystem::exists(path)) {
      state.SkipWithError(("missing asset " + path).c_str());
      return nullptr;
    }
    c->mesh = std::make_shared<Mesh>(readMeshFile(path, io::BuildOptions{}, intr).mesh);
  }
  auto [lo, hi] = c->mesh->bounds();
  c->r = rel * (hi - lo).norm();
  std::vector<uint8_t> macro;
  if (classified) macro = classify::classifyMacroSurfaces(*c->mesh, c->r, intr).macro;
  for (auto f : c->mesh->om().faces()) {
    const uint8_t m = classified ? macro[f.idx()] : 1;
    c->mesh->macro[f] = m;
    c->macroFaces += m;
  }
  return (cache[key] = std::move(c)).get();
}

// A copy of `m` whose topology is its own and has no memoized hashes (as a mesh freshly read): a replay over it
// pays the full input check (the topology hash walk), a simplification its hashing (the Simplifier hashes an
// unhashed input in its corner pass and memoizes the result). The copy keeps the canonical-connectivity flag, as
// a mesh freshly read has it.
Mesh unhashedCopy(const Mesh& m) {
  Mesh c(m);
  c.unshareTopology();  // copies the shared topology; the copy's hashes are computed on first use
  return c;
}

void BM_Simplify(benchmark::State& state) {
  const int which = int(state.range(0));
  const bool classified = state.range(1) != 0;
  const double rel = double(state.range(2)) * 1e-4;
  const Case* c = getCase(which, classified, rel, state);
  if (!c) return;
  const bool qem = state.range(3) != 0;
  state.SetLabel(std::string(assetName(which)) + (classified ? " classified" : " all_macro") + (qem ? " qem" : " volume"));
  Interrupter intr;
  S::Options o;
  o.resolution = c->r;
  o.placement = qem ? S::Placement::Qem : S::Placement::Volume;
  S::Stats st;
  double loop = 1e30, setup = 1e30, best = 1e30;
  long faults = 0;
  for (auto _ : state) {  // what the Simplify node does: simplify, then replay over its own input (no re-hash)
    state.PauseTiming();
    const Mesh in = unhashedCopy(*c->mesh);  // a fresh input each time: the simplification pays its hashing
    const long f0 = minorFaults();
    const auto t0 = std::chrono::steady_clock::now();
    state.ResumeTiming();
    auto rec = S::simplifyMacroSurfaces(in, o, intr, &st);
    auto out = S::replayPrefilterOnInput(*rec, in, intr);
    benchmark::DoNotOptimize(out.get());
    state.PauseTiming();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    faults += minorFaults() - f0;
    out.reset(), rec.reset();  // the node's outputs live on in the cache: their release is not the node's time
    state.ResumeTiming();
    loop = std::min(loop, st.loopSeconds), setup = std::min(setup, st.setupSeconds);
  }
  // Minor page faults per run (first touch of memory the allocator took fresh from the kernel: each costs ~10 us on
  // the Firecracker VMs here, so the mean time depends on how much of the node's memory the allocator recycles from
  // the previous iteration) and the fastest run per collapse.
  state.counters["faults"] = double(faults) / double(state.iterations());
  state.counters["best_s_per_collapse"] = st.collapses ? best / double(st.collapses) : 0.0;
  // The node's time split (best iteration, wall clock): the collapse loop alone per collapse, and its set-up
  // (active region, quadrics, first evaluation of every edge, heapify); the rest of the node's time is the
  // input checks, the output mesh and the replay.
  state.counters["loop_s_per_collapse"] = st.collapses ? loop / double(st.collapses) : 0.0;
  state.counters["setup_ms"] = setup * 1e3;
  state.counters["faces_in"] = double(st.inputFaces);
  state.counters["macro_faces"] = double(c->macroFaces);
  state.counters["faces_out"] = double(st.outputFaces);
  state.counters["collapses"] = double(st.collapses);
  state.counters["pops"] = double(st.heapPops);
  state.counters["evals"] = double(st.evaluations);
  state.counters["rej_len"] = double(st.rejectedLength);
  state.counters["rej_link"] = double(st.rejectedLink);
  state.counters["rej_flip"] = double(st.rejectedFlip);
  // Seconds per collapse (shown with an SI prefix, e.g. 3.1u = 3.1 us), whole node cost / collapses.
  state.counters["s_per_collapse"] =
      benchmark::Counter(double(st.collapses), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["s_per_face_in"] =
      benchmark::Counter(double(st.inputFaces), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// Replay of the record over the mesh's attributes (PrefilterReplay: checked replay) and its speed-up over one
// full simplification (the Simplify node: simplify + replay over its own input, replayPrefilterOnInput) timed in
// the same run. replay_ms / speedup: the input's topology hashes are memoized (computed once per topology: a mesh
// loaded from the cache has them from deserialization; meshes that only change attributes share them).
// replay_cold_ms / speedup_cold: the input check hashes the input's topology first. *_wall: the same timed by the
// wall clock.
void BM_Replay(benchmark::State& state) {
  const int which = int(state.range(0));
  const bool classified = state.range(1) != 0;
  const double rel = double(state.range(2)) * 1e-4;
  const Case* c = getCase(which, classified, rel, state);
  if (!c) return;
  state.SetLabel(std::string(assetName(which)) + (classified ? " classified" : " all_macro"));
  Interrupter intr;
  S::Options o;
  o.resolution = c->r;
  double full = 1e30, fullWall = 1e30;
  std::shared_ptr<CollapseRecord> rec;
  for (int i = 0; i < 6; ++i) {
    const Mesh in = unhashedCopy(*c->mesh);  // unhashed input: the simplification pays its hashing
    const bool wall = i >= 3;
    const double t0 = wall ? wallSeconds() : cpuSeconds();
    rec = S::simplifyMacroSurfaces(in, o, intr);
    auto out = S::replayPrefilterOnInput(*rec, in, intr);  // the Simplify node's work
    benchmark::DoNotOptimize(out.get());
    if (wall) fullWall = std::min(fullWall, wallSeconds() - t0);
    else full = std::min(full, cpuSeconds() - t0);
  }
  double best = 1e30, cold = 1e30, coldWall = 1e30, hashT = 1e30;
  long faults = 0;
  // One replay over a fresh unhashed copy of the input (its check hashes the topology first), timed by `now`.
  auto coldReplay = [&](double (*now)()) {
    const Mesh fresh = unhashedCopy(*c->mesh);
    const double t0 = now();
    auto out = S::replayPrefilter(*rec, fresh, intr);
    benchmark::DoNotOptimize(out.get());
    return now() - t0;
  };
  for (auto _ : state) {
    const long f0 = minorFaults();
    double t0 = cpuSeconds();
    auto out = S::replayPrefilter(*rec, *c->mesh, intr);
    benchmark::DoNotOptimize(out.get());
    best = std::min(best, cpuSeconds() - t0);
    faults += minorFaults() - f0;
    out.reset();
    cold = std::min(cold, coldReplay(cpuSeconds));
    const Mesh fresh = unhashedCopy(*c->mesh);
    t0 = cpuSeconds();
    benchmark::DoNotOptimize(fresh.topologyHashes());
    hashT = std::min(hashT, cpuSeconds() - t0);
    coldWall = std::min(coldWall, coldReplay(wallSeconds));
  }
  state.counters["collapses"] = double(rec->ops.size());
  state.counters["full_ms"] = full * 1e3;
  state.counters["replay_ms"] = best * 1e3;
  state.counters["speedup"] = full / best;
  // Minor page faults per (memoized) replay: its output columns are fresh memory unless the allocator recycles the
  // previous iteration's (~9 us per 4 KiB page on the VMs here). On oak_film after other benchmarks in the same
  // process, tbbmalloc's large-object cache returns them to the kernel: 2,096 faults, ~21 ms against a ~3.4 ms
  // replay, until the columns and the replay buffer took 2 MiB pages (LargeArrayAllocator, lodgraph/memory.hpp):
  // 53 faults, 4.3 ms (see README).
  state.counters["replay_faults"] = double(faults) / double(state.iterations());
  state.counters["replay_cold_ms"] = cold * 1e3;
  // The cold replay's input check alone: the topology hash walk over an unhashed copy.
  state.counters["hash_ms"] = hashT * 1e3;
  state.counters["speedup_cold"] = full / cold;
  // The same two, timed by the wall clock (best of the iterations): cpuSeconds() is a system call, after which
  // the VMs here take ~13 us longer over the ~2 MB of oak_medium's topology (tests/bench/simplify_once.cpp
  // measures it); steady_clock reads the vDSO.
  state.counters["full_wall_ms"] = fullWall * 1e3;
  state.counters["replay_cold_wall_ms"] = coldWall * 1e3;
  state.counters["speedup_cold_wall"] = fullWall / coldWall;
}

// Replay vs full simplification on every level of a LoD chain: level k simplifies the previous
// level's output at r_k = 0.0025 x 2^k x bbox diagonal (k = 0..4), macro flags from
// ClassifyMacroSurfaces at r_k (not timed). replay_ms / replay_cold_ms as in BM_Replay (memoized / unhashed
// input topology). Args: asset (0 oak_medium, 1 spot, 2 oak_film), level.
struct Level {
  std::shared_ptr<Mesh> mesh;  // input of the level, with macro flags
  double r = 0;
};
const std::vector<Level>* getChain(int which, benchmark::State& state) {
  static std::map<int, std::vector<Level>> cache;
  auto it = cache.find(which);
  if (it != cache.end()) return &it->second;
  const std::string path = assetFile(which);
  if (!std::filesystem::exists(path)) {
    state.SkipWithError(("missing asset " + path).c_str());
    return nullptr;
  }
  Interrupter intr;
  std::vector<Level> chain;
  auto cur = std::make_shared<Mesh>(readMeshFile(path, io::BuildOptions{}, intr).mesh);
  auto [lo, hi] = cur->bounds();
  const double diag = (hi - lo).norm();
  for (int k = 0; k < 5; ++k) {
    Level L;
    L.r = 0.0025 * std::ldexp(1.0, k) * diag;
    auto macro = classify::classifyMacroSurfaces(*cur, L.r, intr).macro;
    for (auto f : cur->om().faces()) cur->macro[f] = macro[f.idx()];
    L.mesh = cur;
    chain.push_back(L);
    S::Options o;
    o.resolution = L.r;
    auto rec = S::simplifyMacroSurfaces(*cur, o, intr);
    cur = S::replayPrefilter(*rec, *cur, intr);
  }
  return &(cache[which] = std::move(chain));
}

void BM_ReplayLevels(benchmark::State& state) {
  const int which = int(state.range(0)), level = int(state.range(1));
  const auto* chain = getChain(which, state);
  if (!chain) return;
  const Level& L = (*chain)[size_t(level)];
  state.SetLabel(std::string(assetName(which)) + " level " + std::to_string(level));
  Interrupter intr;
  S::Options o;
  o.resolution = L.r;
  S::Stats st;
  double full = 1e30;
  std::shared_ptr<CollapseRecord> rec;
  for (int i = 0; i < 3; ++i) {
    const Mesh in = unhashedCopy(*L.mesh);  // unhashed input: the simplification pays its hashing
    const double t0 = cpuSeconds();
    rec = S::simplifyMacroSurfaces(in, o, intr, &st);
    auto out = S::replayPrefilterOnInput(*rec, in, intr);  // the Simplify node's work
    benchmark::DoNotOptimize(out.get());
    full = std::min(full, cpuSeconds() - t0);
  }
  double best = 1e30, cold = 1e30, hashT = 1e30, floorT = 1e30;
  const Rgb* ial = L.mesh->albedo.data();
  const Rgb* isp = L.mesh->specular.data();
  const Sggx* isg = L.mesh->sggx.data();
  const float* icov = L.mesh->coverage.data();
  const int32_t* imat = L.mesh->material.data();
  const size_t nfo = rec->outFaceSource.size();
  for (auto _ : state) {
    double t0 = cpuSeconds();
    auto out = S::replayPrefilter(*rec, *L.mesh, intr);  // memoized topology hashes
    benchmark::DoNotOptimize(out.get());
    best = std::min(best, cpuSeconds() - t0);
    out.reset();
    {
      const Mesh fresh = unhashedCopy(*L.mesh);
      t0 = cpuSeconds();
      out = S::replayPrefilter(*rec, fresh, intr);  // the input check hashes the topology first
      benchmark::DoNotOptimize(out.get());
      cold = std::min(cold, cpuSeconds() - t0);
      out.reset();
    }
    // Where the replay's time goes, timed in the same iteration: the input check's hash walk on an unhashed
    // topology, and the floor of any replay that materialises its output: gathering the output's per-face
    // attributes (56 bytes a face: albedo, specular, SGGX, coverage, material) into fresh arrays.
    {
      const Mesh fresh = unhashedCopy(*L.mesh);
      t0 = cpuSeconds();
      benchmark::DoNotOptimize(fresh.topologyHashes());
      hashT = std::min(hashT, cpuSeconds() - t0);
    }
    t0 = cpuSeconds();
    {
      std::unique_ptr<Rgb[]> al(new Rgb[nfo]), sp(new Rgb[nfo]);
      std::unique_ptr<Sggx[]> sg(new Sggx[nfo]);
      std::unique_ptr<float[]> cov(new float[nfo]);
      std::unique_ptr<int32_t[]> mat(new int32_t[nfo]);
      for (size_t f = 0; f < nfo; ++f) {
        const uint32_t F = rec->outFaceSource[f];
        al[f] = ial[F], sp[f] = isp[F], sg[f] = isg[F], cov[f] = icov[F], mat[f] = imat[F];
      }
      benchmark::DoNotOptimize(al.get()), benchmark::DoNotOptimize(sp.get()), benchmark::DoNotOptimize(sg.get());
      benchmark::DoNotOptimize(cov.get()), benchmark::DoNotOptimize(mat.get());
    }
    floorT = std::min(floorT, cpuSeconds() - t0);
  }
  state.counters["hash_ms"] = hashT * 1e3;
  state.counters["floor_ms"] = floorT * 1e3;
  state.counters["full_per_floor"] = full / floorT;  // the largest speed-up a replay that writes its output can have
  state.counters["replay_cold_ms"] = cold * 1e3;
  state.counters["speedup_cold"] = full / cold;
  state.counters["faces_in"] = double(st.inputFaces);
  state.counters["macro_faces"] = double(st.macroFaces);
  state.counters["collapses"] = double(st.collapses);
  state.counters["full_ms"] = full * 1e3;
  state.counters["replay_ms"] = best * 1e3;
  state.counters["speedup"] = full / best;
}

// Output fingerprint (not a timing): hash of every level's collapse record, replayed mesh (serialized) and
// in-memory OpenMesh connectivity (halfedge to-vertex / next, face halfedge: what the next level's edge
// ids depend on), over the 5-level classified chain of BM_ReplayLevels plus the all-macro case at
// r = 0.03 x diagonal. Label = hex digest. Used to check that a speed change keeps the bytes identical:
// run it against two builds of the library (LD_LIBRARY_PATH) and compare the labels.
// Args: asset (0 oak_medium, 1 spot, 2 oak_film, 3 icosphere7), placement (0 volume, 1 qem).
void BM_OutputHash(benchmark::State& state) {
  const int which = int(state.range(0));
  const std::string path = which == 3 ? std::string() : assetFile(which);
  if (which != 3 && !std::filesystem::exists(path)) return state.SkipWithError(("missing asset " + path).c_str());
  Interrupter intr;
  Hasher h;
  auto addMesh = [&](const Mesh& m) {
    ByteWriter w;
    serializeMesh(m, w);
    h.add(w.bytes());
    const TriMesh& om = m.om();
    for (size_t i = 0; i < om.n_halfedges(); ++i) {
      const TriMesh::HalfedgeHandle hh{int(i)};
      h.add(uint64_t(uint32_t(om.to_vertex_handle(hh).idx())) | uint64_t(uint32_t(om.next_halfedge_handle(hh).idx())) << 32);
    }
    for (size_t f = 0; f < om.n_faces(); ++f) h.add(uint64_t(om.halfedge_handle(TriMesh::FaceHandle(int(f))).idx()));
    for (size_t v = 0; v < om.n_vertices(); ++v) h.add(uint64_t(uint32_t(om.halfedge_handle(TriMesh::VertexHandle(int(v))).idx())));
  };
  for (auto _ : state) {
    auto base = which == 3 ? makeIcosphere(7) : std::make_shared<Mesh>(readMeshFile(path, io::BuildOptions{}, intr).mesh);
    auto [lo, hi] = base->bounds();
    const double diag = (hi - lo).norm();
    S::Options o;
    o.placement = state.range(1) ? S::Placement::Qem : S::Placement::Volume;
    for (int variant = 0; variant < 2; ++variant) {
      std::shared_ptr<Mesh> cur = std::make_shared<Mesh>(*base);
      for (int k = 0; k < (variant ? 1 : 5); ++k) {
        o.resolution = variant ? 0.03 * diag : 0.0025 * std::ldexp(1.0, k) * diag;
        std::vector<uint8_t> macro;
        if (!variant) macro = classify::classifyMacroSurfaces(*cur, o.resolution, intr).macro;
        for (auto f : cur->om().faces()) cur->macro[f] = variant ? 1 : macro[f.idx()];
        auto rec = S::simplifyMacroSurfaces(*cur, o, intr);
        ByteWriter w;
        serializeCollapseRecord(*rec, w);
        h.add(w.bytes());
        addMesh(*rec->geometry);
        cur = S::replayPrefilter(*rec, *cur, intr);
        addMesh(*cur);
      }
    }
  }
  state.SetLabel(std::string(assetName(which)) + (state.range(1) ? " qem " : " volume ") + h.digest().hex());
}

#ifdef LODGRAPH_HAVE_MESHOPTIMIZER
// meshopt_simplify on the same mesh, asked for our output triangle count (all faces; no error bound).
void BM_Meshopt(benchmark::State& state) {
  const int which = int(state.range(0));
  const double rel = double(state.range(2)) * 1e-4;
  const Case* c = getCase(which, state.range(1) != 0, rel, state);
  if (!c) return;
  state.SetLabel(std::string(assetName(which)) + " meshopt_simplify");
  Interrupter intr;
  S::Options o;
  o.resolution = c->r;
  S::Stats st;
  S::simplifyMacroSurfaces(*c->mesh, o, intr, &st);
  const TriMesh& om = c->mesh->om();
  std::vector<float> pos;
  for (auto v : om.vertices())
    for (int k = 0; k < 3; ++k) pos.push_back(float(om.point(v)[k]));
  std::vector<unsigned> idx;
  for (auto f : om.faces())
    for (auto v : om.fv_range(f)) idx.push_back(unsigned(v.idx()));
  std::vector<unsigned> dst(idx.size());
  size_t outIdx = 0;
  for (auto _ : state) {
    outIdx = meshopt_simplify(dst.data(), idx.data(), idx.size(), pos.data(), om.n_vertices(), 12, st.outputFaces * 3,
                              1.0f, 0, nullptr);
    benchmark::DoNotOptimize(dst.data());
  }
  const double removed = double(idx.size() - outIdx) / 3.0;
  state.counters["faces_in"] = double(om.n_faces());
  state.counters["faces_out"] = double(outIdx / 3);
  state.counters["collapses"] = removed / 2;  // an interior collapse removes two triangles
  state.counters["s_per_collapse"] =
      benchmark::Counter(removed / 2, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["s_per_face_in"] =
      benchmark::Counter(double(om.n_faces()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
#endif

// Args: asset (0 oak_medium, 1 spot, 2 oak_film, 3 icosphere7), classified (0/1), r in 1e-4 x bbox
// diagonal, placement (0 volume = default, 1 qem; BM_Simplify only).
// Loading a mesh from the cache: deserializeMesh (connectivity in bulk by TriConnectivityBuilder, attributes,
// UVs, topology hashes) side by side with OpenMesh's own add_face sequence over the same faces alone (connectivity
// and UVs only: what deserializeMesh's face loop called before, without its reads and checks).
void BM_MeshDeserialize(benchmark::State& state) {
  const int which = int(state.range(0));
  const bool openmesh = state.range(1) != 0;
  const Case* c = getCase(which, false, 0.03, state);
  if (!c) return;
  state.SetLabel(std::string(assetName(which)) + (openmesh ? " openmesh add_face (connectivity only)" : " deserializeMesh"));
  ByteWriter w;
  serializeMesh(*c->mesh, w);
  const std::string bytes = w.bytes();
  for (auto _ : state) {
    if (openmesh) {
      TriMesh om = lodgraph::test::addFaceReference(c->mesh->om());
      benchmark::DoNotOptimize(om.n_faces());
    } else {
      ByteReader r(bytes);
      auto m = deserializeMesh(r);
      benchmark::DoNotOptimize(m.get());
    }
  }
  state.counters["faces"] = double(c->mesh->faceCount());
  state.counters["MB"] = double(bytes.size()) * 1e-6;
  state.counters["s_per_face"] =
      benchmark::Counter(double(c->mesh->faceCount()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_MeshDeserialize)->ArgsProduct({{1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond)->MinTime(0.3);

void Args(benchmark::internal::Benchmark* b) {
  b->Args({3, 0, 100, 0});
  b->Args({1, 0, 300, 0});
  b->Args({0, 0, 300, 0})->Args({0, 1, 100, 0});
  b->Args({2, 0, 300, 0})->Args({2, 1, 50, 0});
  b->Unit(benchmark::kMillisecond);
}
// The all-macro cases at the next two LoD resolutions (the paper doubles r per level: 2r, 4r with r = 0.03 x
// diagonal), BM_Simplify and BM_Meshopt side by side: how the per-collapse cost depends on the share of faces that
// collapse (362 collapses on oak_medium's 13.8k faces at r: its passes over every face, the input pass with the
// topology hash and the output mesh build, then cost as much as the collapse loop).
void LevelArgs(benchmark::internal::Benchmark* b) {
  for (int which : {0, 1, 2})
    for (int rel : {600, 1200}) b->Args({which, 0, rel, 0});
  b->Unit(benchmark::kMillisecond);
}

}  // namespace

// Warm-up: the allocator's first runs in a process take every large block fresh from the kernel (faults).
BENCHMARK(BM_Simplify)->Apply(Args)->Args({3, 0, 100, 1})->Args({1, 0, 300, 1})->Args({2, 0, 300, 1})->MinTime(0.5)->MinWarmUpTime(1.0);
BENCHMARK(BM_Simplify)->Name("BM_SimplifyLevels")->Apply(LevelArgs)->MinTime(0.5)->MinWarmUpTime(0.5);
BENCHMARK(BM_Replay)->Apply(Args)->MinTime(0.5)->MinWarmUpTime(0.5);
BENCHMARK(BM_OutputHash)->ArgsProduct({{0, 1, 2, 3}, {0, 1}})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_ReplayLevels)->ArgsProduct({{0, 1, 2}, {0, 1, 2, 3, 4}})->Unit(benchmark::kMillisecond)->MinTime(0.2);
#ifdef LODGRAPH_HAVE_MESHOPTIMIZER
BENCHMARK(BM_Meshopt)->Apply(Args)->MinTime(0.5);
BENCHMARK(BM_Meshopt)->Name("BM_MeshoptLevels")->Apply(LevelArgs)->MinTime(0.5);
#endif
