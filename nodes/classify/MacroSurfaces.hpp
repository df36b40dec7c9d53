// Macro-surface analysis (Loubet & Neyret 2017, "Hybrid mesh-volume LoDs", Sec. 3.1 and Appendix A).
//
// Step 1, per triangle: x = the triangle's barycenter, S = the sphere of radius r centred at x,
// B = the closed ball bounded by S. I = the points of M ∩ S connected to x inside M ∩ B. The
// triangle is a *potential* macro-surface iff I has exactly one connected component.
// Step 2: connected pieces of potential-macro triangles (edge adjacency on the welded mesh) are
// kept iff their minimal bounding sphere is larger than S (radius > r).
//
// How the topology of I is computed (Appendix A, made exact):
//  * Every T ∩ B is convex (triangle ∩ ball), hence connected. Two triangles' pieces touch iff they
//    share an edge e with e ∩ B ≠ ∅ or a vertex inside B. So the component of M ∩ B holding x is
//    found by a flood fill over faces from x's triangle along such edges (and, at non-manifold
//    vertices inside B, to every face of the vertex): only triangles reachable inside B are visited.
//  * Symbolic perturbation: the sphere radius is taken as r − ε (ε → 0+). A vertex p is inside iff
//    |p − x|² < r² (a vertex exactly on S counts as outside); an edge with both ends outside crosses
//    S twice iff its closest point to x is interior to the edge and strictly inside, otherwise 0
//    times; an edge with one end inside crosses exactly once. These predicates are evaluated once per
//    vertex/edge and query (edges with their endpoints in a canonical, position-sorted order), so the
//    two triangles of an edge always agree: the result is consistent whatever the rounding.
//  * Within a triangle, the circle S ∩ plane(T) meets T in arcs; walking ∂T, crossing points
//    alternate between entering and leaving the disk, and each arc joins a leaving point to the next
//    entering point (T ∩ disk is convex, so the order along ∂T is the order along its boundary).
//    The arcs are thus derived purely combinatorially from the vertex/edge predicates, and a
//    union-find over crossing points (keyed by edge) glues arcs across shared edges. Boundary edges
//    simply end the curve. The only closed loop that cannot be seen on edges is the whole circle
//    inside x's own triangle (a triangle larger than B): it is detected as "all three vertices
//    outside and no edge crossing" for the start triangle (x lies inside it, so the disk does).
//  * The number of components of I is (#crossing points) − (#successful unions) (+1 for that loop).
// Cost per triangle is proportional to the number of faces reachable inside B (stamp arrays per
// thread, no per-query allocation), never quadratic.
//
// Degenerate input treatment (documented): an empty mesh gives an empty result; non-finite vertex
// coordinates throw InputError; r ≤ 0 or non-finite throws ParamError("resolution"); faces marked
// deleted are ignored (flag 0, components −1); zero-area triangles are handled like any other
// (their barycenter lies on an edge); non-manifold vertices connect all their fans (a vertex inside B
// links every face around it); complex (non-manifold) edges cannot exist in an OpenMesh mesh (the
// readers split them), so such faces are connected only through their shared vertices.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/interrupter.hpp"

namespace lodgraph::classify {

using Vec3 = OpenMesh::Vec3d;

// Flat, cache-friendly view of the mesh's half-edge topology (built once from OpenMesh).
struct MacroTopology {
  std::vector<Vec3> pos;                   // per vertex
  std::vector<std::array<int32_t, 3>> fv;  // per face: vertices in the face's order
  std::vector<std::array<int32_t, 3>> fe;  // per face: edge i joins fv[i] -> fv[(i+1)%3]
  std::vector<std::array<int32_t, 3>> ff;  // per face: face across edge i (-1: boundary)
  std::vector<uint8_t> feSameDir;          // per face, bit i: edge i runs in the edge's canonical direction
  std::vector<std::array<int32_t, 2>> ev;  // per edge: endpoints in canonical order (lexicographic position)
  std::vector<uint8_t> faceValid;          // 0: deleted face (ignored)
  std::vector<int32_t> nmStart;            // CSR over vertices: faces around non-manifold vertices only
  std::vector<int32_t> nmFaces;
  size_t nonManifoldVertices = 0;
  size_t faces() const { return fv.size(); }
};

// Builds the topology. Throws InputError on non-finite coordinates.
MacroTopology buildMacroTopology(const Mesh& m);

// The barycenter of face f, summed in a canonical (position-sorted) order so it does not depend on
// the vertex order.
Vec3 faceBarycenter(const MacroTopology& t, int32_t f);

// Per-thread scratch (stamp arrays sized to the mesh; reused across queries, never cleared).
struct ClassifyScratch {
  uint32_t query = 0;
  std::vector<uint32_t> faceStamp, vertStamp, edgeStamp;
  std::vector<uint8_t> vertInside;
  std::vector<uint8_t> edgeCross;   // 0, 1 or 2 crossings of S
  std::vector<int32_t> edgeNode;    // first union-find node of the edge's crossing points
  std::vector<int32_t> parent;      // union-find over crossing points of the current query
  std::vector<int32_t> stack;
  void prepare(const MacroTopology& t);
};

struct ComponentsResult {
  int32_t components = 0;  // connected components of I
  int32_t visitedFaces = 0;  // faces reached inside B (cost measure)
};

// Number of connected components of I for the sphere of radius r centred at x, x a point of face f
// (x is assumed to lie on face f; Appendix A).
ComponentsResult componentsOfI(const MacroTopology& t, int32_t f, const Vec3& x, double r, ClassifyScratch& s);

// Minimal bounding sphere (Welzl's move-to-front algorithm with a deterministic point order; exact up
// to a relative floating-point tolerance of 1e-10 on the containment tests). Empty input: radius -1.
struct Sphere {
  Vec3 center{0, 0, 0};
  double radius = -1;
};
Sphere minimalBoundingSphere(std::vector<Vec3> points);

struct ClassifyResult {
  std::vector<uint8_t> macro;        // per face: final macro-surface flag (step 2)
  std::vector<uint8_t> potential;    // per face: step-1 flag (I has exactly one component)
  std::vector<int32_t> components;   // per face: number of components of I (-1: deleted face)
  std::vector<int32_t> piece;        // per face: piece id of potential-macro faces, -1 otherwise
  // per piece: the minimal bounding sphere radius R, or the bound that already decided R > r:
  // half the AABB diagonal when that is ≤ r (an upper bound), half the largest AABB extent when that
  // is > r (a lower bound); Welzl's exact R otherwise.
  std::vector<double> pieceRadius;
  std::vector<uint8_t> pieceKept;    // per piece: radius > r
  std::vector<int32_t> pieceFaces;   // per piece: face count
  size_t macroFaces = 0, potentialFaces = 0, keptPieces = 0;
  uint64_t visitedFaces = 0;         // sum over queries of faces reached inside B
  size_t nonManifoldVertices = 0;
  double step1Seconds = 0, step2Seconds = 0;  // wall-clock (informational, not deterministic)
};

// Full analysis (steps 1 + 2), parallel over triangles with TBB, deterministic for any thread count.
// Throws ParamError("resolution") if r is not finite and > 0; InputError on non-finite coordinates.
ClassifyResult classifyMacroSurfaces(const Mesh& welded, double r, Interrupter& interrupter);
ClassifyResult classifyMacroSurfaces(const MacroTopology& topo, double r, Interrupter& interrupter);

}  // namespace lodgraph::classify
