// Binary PLY with lodgraph's per-face reflectance attributes (inspection output, Loubet & Neyret
// 2017 Sec. 4.2: per-triangle diffuse albedo, specular albedo and SGGX matrix), and a reader for
// PLY files in general (ascii, binary little/big endian) that reads those attributes back.
//
// Layout written by writePlyBytes (binary_little_endian 1.0):
//   element vertex N:  float x, y, z
//   element face M:    list uchar int vertex_indices,
//                      float albedo_r, albedo_g, albedo_b, specular_r, specular_g, specular_b,
//                      float sggx_xx, sggx_yy, sggx_zz, sggx_xy, sggx_xz, sggx_yz, coverage,
//                      [uchar red, green, blue]   (when PlyOptions::faceColors is set)
//                      [list uchar float texcoord, int alpha_map]   (PlyOptions::alphaMaps not empty: a face
//                      whose material's alpha map is in that list gets its 3 corner UVs (u0 v0 u1 v1 u2 v2)
//                      and the map's index in the list; other faces: an empty list and -1)
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "io/mesh_soup.hpp"
#include "lodgraph/data/mesh.hpp"

namespace lodgraph {

struct PlyOptions {
  bool attributes = true;  // write the float face properties
  // Optional per-face debug colours (e.g. macro faces green, sub-resolution faces red); empty: none,
  // else one entry per face.
  std::vector<std::array<uint8_t, 3>> faceColors;
  std::string comment;  // optional header comment
  // Cut-outs: the sorted alpha map files (ExportPly passes alpha::alphaTextureFiles(mesh), the manifest's
  // mesh.alpha_maps); empty: no texcoord / alpha_map properties.
  std::vector<std::string> alphaMaps;
};

// Throws ComputeError if faceColors has the wrong size.
std::string writePlyBytes(const Mesh& m, const PlyOptions& opt = {});

// Reads a PLY (ascii / binary LE / BE). Vertex x, y, z (+ optional u/v, s/t or texture_u/texture_v
// per-vertex UVs); face vertex_indices (or vertex_index), polygons fan-triangulated; the face
// properties above when present (all 13 floats must be present to be used). Throws InputError
// naming the file (and the header line or element index) on malformed data.
io::MeshSoup readPlySoup(std::string_view bytes, const std::string& name);
io::MeshSoup readPlyFile(const std::string& path);
// Reads lodgraph's PLY back into a Mesh, vertex for vertex (no welding).
Mesh readPlyMesh(std::string_view bytes, const std::string& name);

}  // namespace lodgraph
