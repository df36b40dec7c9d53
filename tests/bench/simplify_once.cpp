// One Simplify of an asset with every face macro (the BM_Simplify all-macro case), for instruction-level
// profiles: tests/bench/callgrind_simplify.sh runs it under callgrind, counting Simplifier::run only (set-up and
// collapse loop). Instruction and simulated cache-miss counts are deterministic, unlike timings on a shared VM.
// Usage: lodgraph_simplify_once <mesh file> <r as a fraction of the bbox diagonal> <placement: 0 volume, 1 qem>
#include <cstdio>
#include <cstdlib>

#include "io/ReadMesh.hpp"
#include "simplify/edge_collapse.hpp"

using namespace lodgraph;
namespace S = lodgraph::simplify;

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MESH REL PLACEMENT(0 volume, 1 qem)\n", argv[0]);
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
  S::simplifyMacroSurfaces(m, o, intr, &st);
  std::printf("faces %zu collapses %zu pops %zu evaluations %zu\n", st.inputFaces, st.collapses, st.heapPops, st.evaluations);
  return 0;
}
