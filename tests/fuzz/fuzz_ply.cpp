// libFuzzer target: the PLY reader (nodes/common/ply.cpp; ascii, binary little and big endian) and
// the soup → mesh conversion.
//
// readPlySoup / readPlyMesh must succeed or throw a lodgraph::Error. On success: indices are in
// range, the per-face attribute arrays (when present) have one entry per triangle, buildMesh's
// counts add up, and lodgraph's own PLY round-trips: writePlyBytes(readPlyMesh(x)) read back gives
// the same vertex and face counts and the same bytes when written again (after the first write,
// which quantizes positions to float32).
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "common/ply.hpp"
#include "fuzz_common.hpp"
#include "io/mesh_soup.hpp"

using namespace lodgraph;

namespace {
void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_ply: invariant violated: %s\n", what);
    std::abort();
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view bytes(reinterpret_cast<const char*>(data), size);
  fuzz::expectCleanFailure(
      [&] {
        io::MeshSoup soup = readPlySoup(bytes, "fuzz.ply");
        const size_t nt = soup.trianglesRead();
        check(soup.corners.size() % 3 == 0, "corners come in triangles");
        for (const auto& c : soup.corners) {
          check(c.position >= 0 && size_t(c.position) < soup.positions.size(), "corner position in range");
          check(c.uv >= -1 && (c.uv < 0 || size_t(c.uv) < soup.uvs.size()), "corner uv in range");
        }
        if (soup.attributes) {
          const auto& A = *soup.attributes;
          check(A.albedo.empty() || A.albedo.size() == nt, "albedo per triangle");
          check(A.specular.empty() || A.specular.size() == nt, "specular per triangle");
          check(A.sggx.empty() || A.sggx.size() == nt, "sggx per triangle");
          check(A.coverage.empty() || A.coverage.size() == nt, "coverage per triangle");
        }
        Interrupter intr;
        io::BuildOptions opt;
        io::BuildStats st;
        Mesh mesh = io::buildMesh(soup, opt, st, intr);
        check(st.facesOut + st.droppedDegenerate == nt, "every triangle output or counted as dropped");
      },
      /*allowRuntimeError=*/false);
  fuzz::expectCleanFailure(
      [&] {
        // lodgraph's PLY stores float32 positions, so the first write quantizes (a triangle whose
        // area is nonzero only in double precision becomes degenerate and is dropped on reading,
        // counted: fuzzing found one). From then on writing and reading is a fixed point.
        Mesh first = readPlyMesh(bytes, "fuzz.ply");
        Mesh m = readPlyMesh(writePlyBytes(first), "quantized.ply");
        std::string out = writePlyBytes(m);
        Mesh back = readPlyMesh(out, "roundtrip.ply");
        check(back.om().n_vertices() == m.om().n_vertices(), "round trip keeps the vertex count");
        check(back.om().n_faces() == m.om().n_faces(), "round trip keeps the face count");
        check(writePlyBytes(back) == out, "round trip is a fixed point");
      },
      /*allowRuntimeError=*/false);
  return 0;
}
