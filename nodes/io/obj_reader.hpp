// Wavefront OBJ + MTL reader (own parser: errors carry file:line).
//
// OBJ: v, vt, f (v, v/vt, v/vt/vn, v//vn, negative indices, polygons fan-triangulated), usemtl,
// mtllib; vn/g/o/s/l/p and other statements are ignored (normals are recomputed from geometry).
// MTL → Material (nodes use the documented conversions):
//   Kd, map_Kd              diffuse albedo factor and texture
//   Ks, map_Ks              specular albedo factor and texture
//   Pr, map_Pr              perceptual roughness r → GGX α = r² (PBR extension, as glTF); with
//                           map_Pr, Material::roughness holds the perceptual factor (default 1)
//                           and the map perceptual roughness: α = (factor · texel)²
//   Ns (without Pr)         Blinn-Phong exponent → GGX α = sqrt(2 / (Ns + 2)) (Walter et al. 2007);
//                           without Pr and Ns the Material default α = 0.5 is kept
//   d / Tr, map_d           opacity (Tr = 1 − d) and alpha texture
//   norm, map_Bump, bump    tangent-space normal map (the common exporter convention)
// Texture statements may carry options (-o, -s, -t, -bm, -clamp, -mm, -imfchan, -blendu, ...);
// they are skipped (with a warning for the ones that change sampling). File names may contain
// spaces and Windows separators (".\\tex.jpg" → "<mtl dir>/tex.jpg"); paths are made absolute
// relative to the MTL file's directory.
#pragma once
#include <string>

#include "io/mesh_soup.hpp"

namespace lodgraph::io {

MeshSoup readObj(const std::string& path, Interrupter& intr);
// The MTL files an OBJ names (absolute paths, existing or not), for cache keys.
std::vector<std::string> objMaterialLibraries(const std::string& objPath);
// Parses one MTL file into materials (appended), for tests and tools.
void readMtl(const std::string& path, std::vector<Material>& out, std::vector<std::string>& warnings);
// Normalises a texture file name from an asset: Windows separators, leading ".\\", relative to dir.
std::string resolveAssetPath(const std::string& dir, std::string name);

}  // namespace lodgraph::io
