// libFuzzer target: the Wavefront OBJ + MTL reader (nodes/io/obj_reader.cpp) and the soup → half-edge
// mesh conversion (nodes/io/mesh_soup.cpp) that every reader feeds.
//
// Input: OBJ text, optionally followed by a line "@@mtl" and the text of the MTL file. Both are
// written to a per-process temp dir as fuzz.obj / fuzz.mtl (the reader is file based: the OBJ's
// "mtllib fuzz.mtl" reaches the MTL). readObj must succeed or throw a lodgraph::Error; on success
// buildMesh must succeed or throw a lodgraph::Error, and its counts must add up: every triangle
// read is either output or counted as dropped (degenerate), none lost silently.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz_common.hpp"
#include "io/mesh_soup.hpp"
#include "io/obj_reader.hpp"

using namespace lodgraph;
namespace fs = std::filesystem;

namespace {
fs::path gDir;

void writeFile(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(s.data(), std::streamsize(s.size()));
  if (!f) std::abort();
}

void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_obj: invariant violated: %s\n", what);
    std::abort();
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  gDir = fs::temp_directory_path() / ("lodgraph-fuzz-obj-" + std::to_string(getpid()));
  fs::create_directories(gDir);
  std::atexit([] {
    std::error_code ec;
    fs::remove_all(gDir, ec);
  });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string obj(reinterpret_cast<const char*>(data), size), mtl;
  const std::string sep = "\n@@mtl\n";
  if (size_t at = obj.find(sep); at != std::string::npos) {
    mtl = obj.substr(at + sep.size());
    obj.resize(at);
  }
  const fs::path objPath = gDir / "fuzz.obj", mtlPath = gDir / "fuzz.mtl";
  writeFile(objPath, obj);
  std::error_code ec;
  fs::remove(mtlPath, ec);
  if (!mtl.empty() || obj.size() != size) writeFile(mtlPath, mtl);

  fuzz::expectCleanFailure(
      [&] {
        Interrupter intr;
        io::MeshSoup soup = io::readObj(objPath.string(), intr);
        check(soup.corners.size() % 3 == 0, "corners come in triangles");
        for (const auto& c : soup.corners) {
          check(c.position >= 0 && size_t(c.position) < soup.positions.size(), "corner position in range");
          check(c.uv >= -1 && (c.uv < 0 || size_t(c.uv) < soup.uvs.size()), "corner uv in range");
        }
        for (int32_t m : soup.triMaterial) check(m >= -1 && (m < 0 || size_t(m) < soup.materials.size()), "material in range");
        io::BuildOptions opt;
        io::BuildStats st;
        Mesh mesh = io::buildMesh(soup, opt, st, intr);
        check(st.facesOut + st.droppedDegenerate == soup.trianglesRead(), "every triangle output or counted as dropped");
        check(mesh.om().n_faces() == st.facesOut, "face count matches the stats");
      },
      /*allowRuntimeError=*/false);

  // The MTL parser on its own (also reached without a matching mtllib line).
  if (!mtl.empty()) {
    fuzz::expectCleanFailure(
        [&] {
          std::vector<Material> mats;
          std::vector<std::string> warnings;
          io::readMtl(mtlPath.string(), mats, warnings);
        },
        /*allowRuntimeError=*/false);
  }
  return 0;
}
