// One Simplify of an asset with every face macro (the BM_Simplify all-macro case), for instruction-level
// profiles: tests/bench/callgrind_simplify.sh runs it under callgrind, counting Simplifier::run only (set-up and
// collapse loop). Instruction and simulated cache-miss counts are deterministic, unlike timings on a shared VM.
// Usage: lodgraph_simplify_once <mesh file> <r as a fraction of the bbox diagonal> <placement: 0 volume, 1 qem> [N]
// With N: the Simplify node's whole work (simplify, then the replay over its own input) N times after one load, for
// sampling profilers (perf record), whose profile is then not dominated by reading the asset.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <sys/syscall.h>

#include "io/ReadMesh.hpp"
#include "simplify/edge_collapse.hpp"

using namespace lodgraph;
namespace S = lodgraph::simplify;
volatile uint64_t benchmarkSink;

int main(int argc, char** argv) {
  if (argc != 4 && argc != 5) {
    std::fprintf(stderr, "usage: %s MESH REL PLACEMENT(0 volume, 1 qem) [REPEATS]\n", argv[0]);
    return 2;
  }
  Interrupter intr;
  Mesh m = readMeshFile(argv[1], io::BuildOptions{}, intr).mesh;
  for (auto f : m.om().faces()) m.macro[f] = 1;
  auto [lo, hi] = m.bounds();
  S::Options o;
  o.resolution = std::atof(argv[2]) * (hi - lo).norm();
  o.placement = std::atoi(argv[3]) ? S::Placement::Qem : S::Placement::Volume;
  S::Stats st;
  if (argc == 5) {
    // Best of N (wall clock, ms): set-up and loop (Stats; the set-up includes hashing the input), the rest of
    // simplifyMacroSurfaces (input checks, output mesh), the replay.
    double setup = 1e30, loop = 1e30, rest = 1e30, replay = 1e30;
    for (int i = 0, n = std::atoi(argv[4]); i < n; ++i) {
      Mesh in = m;
      in.unshareTopology();  // a topology of its own without memoized hashes (as BM_Simplify): the node's cold case
      const auto t0 = std::chrono::steady_clock::now();
      auto rec = S::simplifyMacroSurfaces(in, o, intr, &st);
      const auto t1 = std::chrono::steady_clock::now();
      auto out = S::replayPrefilterOnInput(*rec, in, intr);
      const auto t2 = std::chrono::steady_clock::now();
      if (!out) return 1;
      setup = std::min(setup, st.setupSeconds * 1e3), loop = std::min(loop, st.loopSeconds * 1e3);
      rest = std::min(rest, std::chrono::duration<double, std::milli>(t1 - t0).count() - (st.setupSeconds + st.loopSeconds) * 1e3);
      replay = std::min(replay, std::chrono::duration<double, std::milli>(t2 - t1).count());
    }
    std::printf("ms: setup %.3f loop %.3f rest %.3f replay %.3f\n", setup, loop, rest, replay);
    // The replay over an input nobody hashed (BM_Replay's replay_cold_ms), its input check's hash walk alone, and
    // that walk right after a system call. On the VMs here a system call costs the next pass over the mesh's ~2 MB
    // ~13 us on oak_medium (0.043 -> 0.056 ms): BM_Replay's clock (CLOCK_THREAD_CPUTIME_ID) is one, this wall
    // clock (vDSO) is not.
    auto rec = S::simplifyMacroSurfaces(m, o, intr);
    double hash = 1e30, hashSys = 1e30, cold = 1e30;
    auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
    for (int i = 0, n = std::atoi(argv[4]); i < n; ++i) {
      for (int sys = 0; sys < 2; ++sys) {
        Mesh a = m;
        a.unshareTopology();
        if (sys) syscall(SYS_getppid);
        const auto t0 = std::chrono::steady_clock::now();
        benchmarkSink = benchmarkSink + a.topologyHashes().geometry.lo;
        double& best = sys ? hashSys : hash;
        best = std::min(best, ms(t0, std::chrono::steady_clock::now()));
      }
      Mesh b = m;
      b.unshareTopology();
      const auto t0 = std::chrono::steady_clock::now();
      auto out = S::replayPrefilter(*rec, b, intr);
      cold = std::min(cold, ms(t0, std::chrono::steady_clock::now()));
    }
    std::printf("cold ms: replay %.4f hash %.4f (after a system call %.4f)\n", cold, hash, hashSys);
  } else {
    S::simplifyMacroSurfaces(m, o, intr, &st);
  }
  std::printf("faces %zu collapses %zu pops %zu evaluations %zu copied faces %zu\n", st.inputFaces, st.collapses, st.heapPops, st.evaluations, st.copiedFaces);
  std::printf("rejected: length %zu link %zu flip %zu error %zu; free vertices %zu locked %zu\n", st.rejectedLength, st.rejectedLink, st.rejectedFlip, st.rejectedError, st.freeVertices, st.lockedVertices);
  return 0;
}
