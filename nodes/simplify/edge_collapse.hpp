// Macro-surface simplification by edge collapse with BRDF pre-filtering.
//
// Implements Loubet & Neyret 2017, "Hybrid mesh-volume LoDs":
//   Sec. 4.1  edge-collapse simplification of macro-surfaces, resolution-based (collapse until no legal
//             collapse is left; no resulting edge longer than the target resolution r), QEM priority;
//             vertex placement QEM-optimal or volume-preserving (Lindstrom & Turk 1998 constraint).
//   Sec. 4.3  pre-filtering of per-triangle reflectance at each collapse: weights of eq. 4.11 from the
//             areas before/after (eq. 4.4, 4.5; sets G and L), applied linearly (eq. 4.12) to diffuse
//             albedo, specular albedo, coverage and the 6 world-space SGGX coefficients. Appendix B proves
//             that these weights satisfy eq. 4.10 (sum_j w'_j w^j_i = w_i), i.e. the mean radiance of the
//             planar neighbourhood is preserved.
//
// The weights depend on geometry only, so simplification produces a CollapseRecord (the log of the
// collapses with their weights, plus the output geometry and the input->output maps), and the
// pre-filtered attributes are obtained by replaying that record over any per-face attribute set of the
// same input geometry (replayPrefilter). The Simplify node itself uses the replay to produce its output,
// so there is a single code path for the attributes.
//
// Policies (documented in the node table as well):
//   - Only edges with at least one "free" endpoint are collapsed. A vertex is locked (never moves, never
//     disappears) if it touches a sub-resolution face (macro == 0), lies on a mesh boundary, is
//     non-manifold or is isolated. A free vertex collapses into a locked neighbour at the locked position.
//     Sub-resolution faces therefore keep their geometry and attributes exactly, and open boundaries
//     (e.g. the uncapped ends of branch cylinders, UV-unwelded seams) stay where they are.
//   - A collapse is legal iff: the collapsed edge and every resulting edge are no longer than r; the link
//     condition holds (the checks of OpenMesh's is_collapse_ok, on the compact structure: output stays a 2-manifold); no surviving face flips
//     (old·new normal > 0) or degenerates; the optional max_error guard holds.
//   - Priority: QEM cost (area-weighted plane quadrics), ties broken by the edge's first corner in face order
//     (independent of the kernel's edge numbering: a cache-loaded input gives the same bytes). Deterministic.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/bytes.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/hash.hpp"
#include "lodgraph/interrupter.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

// One collapse of the log. Vertex/face ids are indices of the *input* mesh (the collapse loop runs on a
// compact indexed copy of the active region, see Simplifier::init, and writes input ids here). Entries [first, first+nL) are the L faces with positive excess
// and their weights c_k (eq. 4.11); entries [first+nL, first+nL+nG) are the G faces with their own
// weight a_j = w_j / w'_j. New attribute of j in G: a_j f_j + (1 - a_j) sum_k c_k f_k; faces in L keep
// theirs (w^j_j = 1).
struct CollapseOp {
  uint32_t from = 0, to = 0;  // `from` is removed and merged into `to`
  double pos[3] = {0, 0, 0};  // new position of `to`
  uint32_t first = 0, nL = 0, nG = 0, pad = 0;
};
static_assert(sizeof(CollapseOp) == 48, "CollapseOp must have no implicit padding (serialized raw)");

// How a replay runs a record (derived from the record alone, never serialized; built once when the record is
// made or loaded, see buildReplayPlan). Faces named by the log get a dense row in order of first use (the rows
// a collapse touches are then mostly near each other); the ops address the rows directly; the output is written
// as segments in output-face order: a run of unfiltered faces copied from consecutive input faces, or one
// filtered face from its row.
struct ReplayPlan {
  std::vector<uint32_t> rowFace;   // row -> input face (first-use order of entryFace)
  std::vector<uint32_t> entryRow;  // entry -> row (parallel to entryFace)
  struct Segment {
    uint32_t in;   // first input face of the run / the filtered face
    uint32_t len;  // run length; 0: one filtered face, whose row is `row`
    uint32_t row;
  };
  std::vector<Segment> segments;  // cover the output faces in order
  bool identity = false;          // no collapse and output face f = input face f: the output is the input's
  size_t memoryBytes() const;
};

struct CollapseRecord {
  uint32_t inVertices = 0, inFaces = 0;
  Hash128 inGeometry;  // TopologyHashes::geometry of the input: positions + face corners (replay checks it)
  Hash128 inUv;        // TopologyHashes::uv of the input: its corner UVs (replay shares the output topology if equal)
  double resolution = 0;
  std::vector<CollapseOp> ops;
  std::vector<uint32_t> entryFace;
  std::vector<float> entryWeight;
  std::vector<int32_t> vertexMap;         // input vertex -> output vertex (LoD N -> N+1, Sec. 6.2)
  std::vector<int32_t> faceMap;           // input face -> output face, -1 if collapsed
  std::vector<uint32_t> outFaceSource;    // output face -> input face; its corner k (from halfedge_handle) is
                                          // the input face's corner k (the same order)
  std::shared_ptr<const Mesh> geometry;   // simplified geometry, default reflectance, macro/source carried; the
                                          // replay's output shares its topology (Mesh copy-on-write)
  std::shared_ptr<const ReplayPlan> plan;  // derived (buildReplayPlan); null: the replay builds one itself
  size_t memoryBytes() const;
};

// The replay plan of `rec` (ops, entries and outFaceSource must be final). O(entries + output faces).
std::shared_ptr<const ReplayPlan> buildReplayPlan(const CollapseRecord& rec);
// The same plan, given runs of output faces known to hold no entry face and to come from consecutive input faces
// (rec.outFaceSource[f + i] == first + i for each run: what Simplify's copy of untouched components makes), each
// appended to the segments whole instead of face by face. Runs in increasing output order, disjoint.
struct PlanRun {
  uint32_t out, first, len;
};
std::shared_ptr<const ReplayPlan> buildReplayPlan(const CollapseRecord& rec, const std::vector<PlanRun>& runs);

void serializeCollapseRecord(const CollapseRecord& r, ByteWriter& w);
std::shared_ptr<const CollapseRecord> deserializeCollapseRecord(ByteReader& r);
LODGRAPH_VALUE_TYPE(CollapseRecord, "CollapseRecord");
// Registers the CollapseRecord port value type (idempotent).
void registerCollapseRecordType();

namespace simplify {

enum class Placement { Qem, Volume };

struct Options {
  double resolution = 0;  // r, world units, > 0
  Placement placement = Placement::Volume;  // default chosen from measured volume changes (Simplify node doc)
  double maxError = 0;  // > 0: reject collapses whose RMS quadric distance exceeds this (world units)
  // Testing aid: after the loop, re-check every remaining edge and count legal collapses (Stats::legalLeft,
  // must be 0: the loop is resolution-based and runs to completion).
  bool verifyTermination = false;
  // Testing aid: the priority queue finds its minimum by a linear scan of its items instead of the 8-ary heap
  // (O(edges) per pop: small meshes only). The (rounded cost, edge id) order is a strict total order, so the result
  // must be the very same bytes: an independent check of the heap.
  bool linearQueue = false;
  // Testing aid: copy the untouched components of a canonical input (see simplifyMacroSurfaces) even where the
  // cost heuristic would rebuild them (a closed mesh, most of a mesh touched). Same output either way.
  bool alwaysCopyUntouched = false;
  // Testing aid: read the input's connectivity through OpenMesh's accessors, as where its kernel does not store
  // plain records (TriConnectivityBuilder::kernelView), instead of the records themselves. Same output either way.
  bool kernelAccessors = false;
};

// Number of filtered channels per face: albedo RGB, specular RGB, coverage, SGGX (6).
constexpr int kChannels = 13;

// Reads / writes the kChannels filtered attributes of every face (index order).
std::vector<double> gatherAttributes(const Mesh& m);
void applyOp(const CollapseRecord& rec, const CollapseOp& op, double* attrs);
// applyOp with the entries' faces addressed through `rows` (parallel to rec.entryFace: the attribute row of each
// entry; rec.entryFace itself for rows indexed by face).
void applyOpRows(const CollapseRecord& rec, const CollapseOp& op, const uint32_t* rows, double* attrs);

// Eq. 4.11 in compact form: from the areas before (A) and after (A', 0 for collapsed faces) of the N
// faces of M, the L faces with positive excess get c_k, the G faces get a_j. Returns false (no mixing
// needed) if the excess is zero.
struct CompactWeights {
  std::vector<uint32_t> lIdx, gIdx;  // indices into the N faces
  std::vector<double> c, a;
};
bool prefilterWeights(const double* areaBefore, const double* areaAfter, size_t n, CompactWeights& out);
// Full matrix W[j*n+i] = w^j_i (weight of old face i in new face j) from the compact form (tests).
std::vector<double> expandWeights(const CompactWeights& cw, const double* areaAfter, size_t n);

struct Stats {
  size_t inputFaces = 0, macroFaces = 0, lockedVertices = 0, freeVertices = 0;
  size_t collapses = 0, outputFaces = 0, outputVertices = 0;
  // Tries found illegal, by cause. rejectedLength also counts the edges kept out of the heap because they failed
  // the length test when re-queued (see Simplifier::queue): diagnostic, like heapPops.
  size_t rejectedLength = 0, rejectedLink = 0, rejectedFlip = 0, rejectedError = 0;
  size_t heapPops = 0;
  size_t evaluations = 0;  // placement + cost evaluations (diagnostic; not in toJson)
  // Output faces whose connectivity was copied from the input's (untouched components of a canonical input, see
  // simplifyMacroSurfaces; diagnostic, not in toJson: the output is the same either way).
  size_t copiedFaces = 0;
  // Wall-clock seconds of the loop's set-up (active region, quadrics, first evaluation of every edge, heapify)
  // and of the collapse loop itself (diagnostic for benchmarks; not deterministic, not in toJson).
  double setupSeconds = 0, loopSeconds = 0;
  size_t legalLeft = 0;  // only with Options::verifyTermination
  nlohmann::json toJson() const;
};

// Simplifies the macro-surfaces of `in` (its reflectance attributes are ignored). If `inlineAttrs` is
// given (gatherAttributes(in)), the weights of each collapse are applied to it as the collapse happens
// (collapse by collapse, indexed by input face), for testing the replay against the collapse loop.
std::shared_ptr<CollapseRecord> simplifyMacroSurfaces(const Mesh& in, const Options& opt, Interrupter& intr,
                                                      Stats* stats = nullptr, std::vector<double>* inlineAttrs = nullptr);

// Applies the record to the per-face attributes of `attributed` (same geometry as the simplified
// input) and returns the simplified mesh with pre-filtered attributes. Throws InputError if the
// geometry does not match the record.
std::shared_ptr<Mesh> replayPrefilter(const CollapseRecord& rec, const Mesh& attributed, Interrupter& intr);
// replayPrefilter for the very mesh `rec` was just computed from (the Simplify node, same object, not
// modified in between): the same result without re-hashing the geometry (rec.inGeometry is its hash).
std::shared_ptr<Mesh> replayPrefilterOnInput(const CollapseRecord& rec, const Mesh& simplifiedInput, Interrupter& intr);

}  // namespace simplify
}  // namespace lodgraph
