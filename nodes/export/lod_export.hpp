// Outputs of the hybrid LoD chain (Loubet & Neyret 2017, Fig. 2 and Sec. 6.2 "Seamless transitions
// between LoDs", Sec. 6.3 / Fig. 12 storage accounting): quick-view OBJ/MTL meshes and the per-level
// manifest with the transition data N -> N+1.
//
// Transition data of level k (from LoD k-1, or the welded input mesh for k = 0, to LoD k):
//   vertex_map[v]    LoD k-1 vertex v -> LoD k vertex (the edge-collapse map of Sec. 6.2, [Hop96]); -1 if v
//                    belongs only to faces that fade out (they are voxelized in LoD k).
//   parent_faces[f]  LoD k face f -> the LoD k-1 face it descends from ("for each triangle in LoD N+1 there is a
//                    corresponding triangle in LoD N": interpolate albedo and SGGX between the two).
//   fade_faces       LoD k-1 faces that fade out (opacity 1 -> 0) during the transition because LoD k voxelizes
//                    them (they left the macro-surfaces at r_k); fade_sources = their `source` ids (input faces).
//   voxels           8:1 correspondence: all levels share one grid origin o; voxel i of level k covers
//                    [o + i r_k, o + (i+1) r_k) and r_{k+1} = 2 r_k, so voxel i of level k+1 covers the level-k
//                    voxels 2i and 2i+1 along each axis (parent of level-k voxel j: floor(j / 2)).
//
// Compact accounting (Fig. 12 / Sec. 6.3): a voxel takes 16 bytes (4 density float, 6 SGGX bytes, 3 specular
// bytes, 3 diffuse bytes) plus index bytes (3 per voxel up to 256^3 grids, 6 up to 65536^3, 12 beyond). A mesh
// takes, in the same spirit, 12 bytes per vertex (3 float32 positions) + 12 bytes per triangle (3 uint32
// indices) + 16 bytes per triangle of reflectance (3 diffuse, 3 specular, 6 SGGX, 1 coverage byte, 3 padding).
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/data/mesh.hpp"

namespace lodgraph::lodexport {

constexpr size_t kMeshBytesPerVertex = 12;
constexpr size_t kMeshBytesPerTriangle = 12 + 16;
inline size_t compactMeshBytes(size_t vertices, size_t triangles) {
  return vertices * kMeshBytesPerVertex + triangles * kMeshBytesPerTriangle;
}

// `sub` must be filterFaces(full, keep) (nodes/mesh/mesh_ops.hpp): its faces are the kept faces of `full`
// in order. Returns, per vertex of `full`, the vertex of `sub` at the same position in the corresponding
// face (-1 if the vertex is used by no kept face). Throws ComputeError if `sub` is not such a subset.
std::vector<int32_t> subsetVertexMap(const Mesh& full, const std::vector<uint8_t>& keep, const Mesh& sub);

// The face's material index if that material has an alpha map (the face keeps its cut-out), else -1.
int cutoutMaterial(const Mesh& m, TriMesh::FaceHandle f);
// Faces of m with a cut-out (cutoutMaterial >= 0).
size_t cutoutFaceCount(const Mesh& m);

// Quick-view OBJ + MTL of a mesh with per-face reflectance. OBJ has no per-face colours, so faces are grouped
// into one material per distinct quantized albedo: the albedo (linear, working colour space) is sRGB-encoded
// and quantized to `levels` steps per channel; the material "a_RRGGBB" (8-bit sRGB code of the step) has Kd =
// the step's linear value, Ks = the mean specular albedo of its faces, d = their mean coverage. Faces keep the
// mesh's face order (so face indices of the OBJ equal those of the PLY and of the manifest); vertices keep
// theirs. Deterministic text ("%.9g").
//
// Cut-outs (cutouts != nullptr): a face whose material has an alpha map keeps its cut-out instead of the
// per-face coverage: it gets its corners' UVs (`vt`, deduplicated in first-use order, `f v/vt`) and the
// material "a_RRGGBB_<k>" (k = the material's index in the mesh) with `map_d` = the alpha map, written
// relative to cutouts->relativeTo when that gives a path without a root (else as stored), and d = the
// material's opacity. The alpha map is read the same way as by BakeAttributes and the renderer (alpha
// channel of an RGBA / grey-alpha map); a MASK cutoff is noted in a comment (MTL has no keyword for it).
struct ObjCutouts {
  std::string relativeTo;  // directory of the OBJ (absolute); empty: texture paths as stored
};
struct ObjFiles {
  std::string obj, mtl;
  size_t materials = 0;
  size_t cutoutFaces = 0;  // faces written with UVs and an alpha map
};
ObjFiles writeObj(const Mesh& m, const std::string& mtlFileName, int levels, const ObjCutouts* cutouts = nullptr);

}  // namespace lodgraph::lodexport
