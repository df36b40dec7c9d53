// A triangle soup as read from a file, and its conversion into the shared half-edge Mesh.
//
// Paper context (Loubet & Neyret 2017, Sec. 3 and 4): macro-surface detection and edge-collapse
// simplification need connectivity across UV seams, so the readers produce a soup with per-corner
// UVs and buildMesh() welds corners by position (tolerance relative to the bounding-box diagonal)
// while keeping UVs per corner (half-edge texcoord2D). Real assets are not clean:
//   - faces whose welded corners coincide or are collinear (zero area) are dropped and counted;
//   - faces OpenMesh's add_face refuses (non-manifold edge/vertex, inconsistent orientation) are
//     split off by duplicating their three vertices and counted;
// so no face that carries area is ever lost.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/interrupter.hpp"

namespace lodgraph::io {

struct SoupCorner {
  int32_t position = -1;  // index into MeshSoup::positions
  int32_t uv = -1;        // index into MeshSoup::uvs, -1: none
};

// Optional per-face attributes read from a file that carries them (lodgraph's own PLY).
struct SoupFaceAttributes {
  std::vector<Rgb> albedo, specular;
  std::vector<Sggx> sggx;
  std::vector<float> coverage;
};

struct MeshSoup {
  std::string sourceName;  // file it came from
  std::vector<OpenMesh::Vec3d> positions;
  std::vector<OpenMesh::Vec2f> uvs;
  std::vector<SoupCorner> corners;      // 3 per triangle
  std::vector<int32_t> triMaterial;     // per triangle, index into materials or -1
  std::vector<int32_t> triSource;       // per triangle, index of the input polygon it came from
  std::vector<Material> materials;
  std::optional<SoupFaceAttributes> attributes;  // per triangle, when the file carried them
  size_t facesRead = 0;                 // polygons as read (before triangulation)
  std::vector<std::string> warnings;    // non-fatal problems found while reading (file:line: ...)
  std::vector<std::string> dependencies;  // other files whose contents define the mesh (MTL, .bin)
  size_t materialsDefined = 0;          // materials defined in the material libraries
  size_t trianglesRead() const { return corners.size() / 3; }
};

struct BuildOptions {
  // Weld distance as a fraction of the bounding-box diagonal (0: exact positions only).
  double weldTolerance = 1e-6;
  // false: keep every input position as its own vertex (exact round trips of lodgraph's PLY).
  bool weld = true;
};

struct BuildStats {
  size_t facesRead = 0;
  size_t trianglesRead = 0;
  size_t verticesRead = 0;
  size_t weldedVertices = 0;       // vertices after welding (before non-manifold duplication)
  size_t droppedDegenerate = 0;    // zero-area triangles dropped
  size_t splitNonManifold = 0;     // triangles split off by duplicating their vertices
  size_t duplicatedVertices = 0;   // vertices added by the splitting
  size_t facesOut = 0;
  size_t verticesOut = 0;
  size_t materials = 0;
};

// Welds positions: returns, for each input position, the index of its representative: the lowest-index earlier
// representative within `tolerance` world units of it (|p_r - p_i|^2 <= tolerance^2; tolerance 0: equal positions,
// -0 == +0), else the position itself. A position with a non-finite coordinate is its own. Deterministic; about
// one hash probe per position (see mesh_soup.cpp); scratch memory 12 to 20 bytes a position.
std::vector<int32_t> weldPositions(const std::vector<OpenMesh::Vec3d>& p, double tolerance,
                                   size_t* uniqueCount = nullptr);

// Builds the half-edge mesh (per-face material/source/attributes set, UVs per corner).
Mesh buildMesh(const MeshSoup& soup, const BuildOptions& opt, BuildStats& stats, Interrupter& intr);

}  // namespace lodgraph::io
