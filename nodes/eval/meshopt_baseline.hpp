// Mesh-only baselines of the appearance evaluation (issue 8; Loubet & Neyret 2017, Sec. 6.3 and Fig. 12/13:
// hybrid LoDs compared with a mesh-only LoD of the same storage). The whole input mesh is simplified with
// meshoptimizer, either `meshopt_simplify` (topology-preserving edge collapses; it cannot merge disconnected
// pieces, so an asset made of disjoint leaf quads stops far above a small budget) or
// `meshopt_simplifySloppy` (vertex clustering on a grid; merges anything), to the largest result whose
// compact byte size (nodes/export/lod_export.hpp compactMeshBytes: 12 bytes/vertex + 28 bytes/triangle, the
// same accounting as our levels) does not exceed a byte budget (our level's mesh + voxel compact bytes).
//
// Budget search: meshoptimizer takes a target index count; the byte size of the result is (nearly) monotone in
// it, so the target triangle count is found by bisection, keeping the largest result within the budget.
// maxError is meshoptimizer's target_error (relative to the mesh extents; 0 = unbounded). With an unbounded error
// meshopt_simplify reaches any budget on disjoint quads by collapsing whole leaves away (a quad's border
// collapses leave a degenerate triangle that is removed); gltfpack 0.18 limits it to 1e-2, where the leaves of a
// tree stay (the ~82% of the faces of issue 8). When even the smallest result meshoptimizer produces (target 0)
// is larger than the budget, that smallest result is returned and budgetMet is false (reported in the node's
// stats, never silently).
//
// Attribute rule (documented, tested): meshoptimizer keeps a subset of the input vertices, so each output
// triangle (a, b, c) is given the per-face attributes (albedo, specular, SGGX, coverage, material, macro,
// source) of ONE input face: among the input faces incident to a, b or c, the one whose centroid is closest to
// the output triangle's centroid (ties: lowest face index). Per-corner UVs: the UV of that vertex's corner in the
// chosen face when it is one of its corners, else of the vertex's corner in its lowest-index incident face.
// Output triangles with a repeated vertex (zero area) are dropped and counted. Faces OpenMesh refuses
// (non-manifold) get their own vertex copies, which count in the bytes. Deterministic (single-threaded
// meshoptimizer on float32 positions, fixed-order search).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/interrupter.hpp"

namespace lodgraph::eval {

enum class MeshoptMode { Simplify, Sloppy };

// One meshoptimizer call: the index buffer (3 per triangle, into the input's vertices) for a target
// triangle count, and meshoptimizer's relative error (multiply by meshopt_simplifyScale for world units).
struct MeshoptIndices {
  std::vector<uint32_t> indices;
  float relativeError = 0.f;
};
MeshoptIndices meshoptSimplifyIndices(const std::vector<float>& positions, const std::vector<uint32_t>& indices,
                                      MeshoptMode mode, size_t targetTriangles, float maxError = 0.f);

// Builds the output mesh for an index buffer into `in`'s vertices, with the attribute rule above.
// droppedDegenerate (optional) receives the number of triangles with a repeated vertex.
Mesh meshFromIndices(const Mesh& in, const std::vector<uint32_t>& indices, size_t* droppedDegenerate, Interrupter& intr);

// Compact bytes (lod_export.hpp) of a mesh.
size_t compactBytes(const Mesh& m);

struct MeshoptResult {
  Mesh mesh;
  size_t trianglesIn = 0, verticesIn = 0, bytesIn = 0;
  size_t trianglesOut = 0, verticesOut = 0, bytes = 0;
  size_t targetBytes = 0;
  size_t targetTriangles = 0;     // the target triangle count passed to meshoptimizer for the result
  size_t minimumBytes = 0;        // bytes of the smallest result meshoptimizer produces (target 0)
  size_t minimumTriangles = 0;
  bool budgetMet = false;
  double relativeError = 0, absoluteError = 0;  // meshoptimizer's error (relative to extents; world units)
  int calls = 0;                  // meshoptimizer calls made by the search
  size_t droppedDegenerate = 0;
};

// Simplifies `in` (its welded vertices and faces) to the largest result with compactBytes <= targetBytes.
// targetBytes >= the input's bytes returns a copy of the input (with the attribute rule, i.e. identical).
MeshoptResult meshoptToBytes(const Mesh& in, MeshoptMode mode, size_t targetBytes, Interrupter& intr, float maxError = 0.f);

}  // namespace lodgraph::eval
