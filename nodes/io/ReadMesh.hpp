// ReadMesh node: OBJ+MTL, glTF 2.0 (.gltf/.glb) or PLY → the shared Mesh (welded by position, UVs
// per corner, materials with absolute texture paths) + read statistics.
// Input stage of Loubet & Neyret 2017 (Sec. 3 needs connectivity, Sec. 4.2 per-triangle materials).
#pragma once
#include <string>
#include <vector>

#include "io/mesh_soup.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/node.hpp"

namespace lodgraph {

struct ReadMeshResult {
  Mesh mesh;
  io::BuildStats stats;
  size_t materialsDefined = 0;
  std::vector<std::string> warnings;
  std::vector<std::string> dependencies;  // MTL / .bin files read besides the mesh file
};

// format: "auto" (by extension), "obj", "gltf", "ply".
ReadMeshResult readMeshFile(const std::string& path, const io::BuildOptions& opt, Interrupter& intr,
                            const std::string& format = "auto");
// The files besides `path` whose contents define the mesh (MTL libraries, glTF buffers).
std::vector<std::string> meshDependencies(const std::string& path, const std::string& format = "auto");
Table readMeshStatsTable(const ReadMeshResult& r);

NodeType makeReadMeshNodeType();

}  // namespace lodgraph
