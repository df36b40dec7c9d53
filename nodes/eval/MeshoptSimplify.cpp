// MeshoptSimplify node: the mesh-only baselines of the appearance evaluation (issue 8; Loubet & Neyret 2017,
// Sec. 6.3 and Fig. 12/13, hybrid LoDs versus a mesh-only LoD of the same storage): meshopt_simplify or
// meshopt_simplifySloppy of the whole input to the compact byte size of our level (eval/meshopt_baseline.hpp).
#include "eval/MeshoptSimplify.hpp"

#include <cmath>

#include "eval/meshopt_baseline.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

double resolveBudgetPointer(const nlohmann::json& doc, const std::string& pointer) {
  if (!pointer.empty() && pointer[0] != '/')
    throw ParamError("budget_pointer", "'" + pointer + "' is not a JSON pointer (must start with '/')");
  const nlohmann::json* cur = &doc;
  size_t pos = 0;
  while (pos < pointer.size()) {
    size_t next = pointer.find('/', pos + 1);
    std::string tok = pointer.substr(pos + 1, next == std::string::npos ? std::string::npos : next - pos - 1);
    pos = next == std::string::npos ? pointer.size() : next;
    for (size_t i; (i = tok.find("~1")) != std::string::npos;) tok.replace(i, 2, "/");
    for (size_t i; (i = tok.find("~0")) != std::string::npos;) tok.replace(i, 2, "~");
    if (cur->is_object()) {
      auto it = cur->find(tok);
      if (it == cur->end()) throw InputError("budget table has no '" + tok + "' at budget_pointer " + pointer);
      cur = &*it;
    } else if (cur->is_array()) {
      if (cur->empty()) throw InputError("budget table: empty array at budget_pointer " + pointer);
      size_t i = cur->size() - 1;
      if (tok != "-") {
        char* end = nullptr;
        unsigned long long v = std::strtoull(tok.c_str(), &end, 10);
        if (tok.empty() || *end != 0 || v >= cur->size())
          throw InputError("budget table: bad array index '" + tok + "' at budget_pointer " + pointer);
        i = size_t(v);
      }
      cur = &(*cur)[i];
    } else {
      throw InputError("budget table: '" + tok + "' below a scalar at budget_pointer " + pointer);
    }
  }
  if (!cur->is_number()) throw InputError("budget table: budget_pointer " + pointer + " is not a number");
  const double v = cur->get<double>();
  if (!(v >= 0) || !std::isfinite(v)) throw InputError("budget table: budget_pointer " + pointer + " is negative or not finite");
  return v;
}

NodeType makeMeshoptSimplifyNodeType() {
  NodeType t;
  t.name = "MeshoptSimplify";
  t.version = 2;
  t.category = "eval";
  t.doc = "Mesh-only baseline of the evaluation (Loubet & Neyret 2017, Sec. 6.3, Fig. 12/13: a mesh-only LoD of the "
          "same storage as the hybrid one): the whole input mesh simplified with meshoptimizer 0.18, `simplify` "
          "(meshopt_simplify, topology-preserving edge collapses: disjoint pieces such as leaf quads cannot merge) or "
          "`sloppy` (meshopt_simplifySloppy, grid vertex clustering), to the largest result whose compact bytes "
          "(12 bytes/vertex + 28 bytes/triangle, as ManifestLevel counts our meshes) fit the target (bisection on "
          "meshoptimizer's target triangle count, error limited by max_error). If even meshoptimizer's smallest result "
          "exceeds the target, that result is output and stats.budget_met is false. Each output face takes all "
          "per-face attributes (albedo, specular, SGGX, coverage, material, macro, source) of one input face: among "
          "the input faces incident to its three (kept) vertices, the one whose centroid is closest to its centroid; "
          "per-corner UVs from that face's corners (else the vertex's lowest-index face). Deterministic.";
  t.inputs = {{"mesh", "Mesh", "The full input mesh with its baked attributes (BakeAttributes.mesh)."},
              {"budget", "Table",
               "Optional table holding the byte budget at budget_pointer (e.g. ManifestLevel.manifest); used when "
               "target_bytes = 0.",
               true}};
  t.outputs = {{"mesh", "Mesh", "The simplified mesh; per-face attributes carried from source faces (rule above)."},
               {"stats", "Table",
                "mode, triangles_in/out, vertices_in/out, bytes_in, bytes, target_bytes, budget_met, face_fraction, "
                "minimum_triangles/minimum_bytes (meshoptimizer's smallest result), error_relative, error (world "
                "units), meshopt_calls, dropped_degenerate."}};
  t.params = {
      enumParam("mode", "simplify", {"simplify", "sloppy"},
                "simplify = meshopt_simplify (topology preserving); sloppy = meshopt_simplifySloppy (vertex "
                "clustering, merges disconnected pieces). Default simplify."),
      floatParam("target_bytes", 0.0, 0, 1e18, "bytes",
                 "Byte budget in compact bytes (12/vertex + 28/triangle). 0 (default): read it from the budget table "
                 "at budget_pointer."),
      stringParam("budget_pointer", "/levels/-/compact_bytes",
                  "JSON pointer into the budget table naming the byte count; a '-' token selects an array's last "
                  "element. Default /levels/-/compact_bytes = the compact bytes (mesh + voxels) of the level just "
                  "appended to a ManifestLevel manifest."),
      floatParam("max_error", 0.01, 0, 1e30, "fraction of the mesh extents",
                 "meshoptimizer's target_error: the largest simplification error relative to the mesh extents "
                 "(meshopt_simplifyScale); 0 = unbounded (only the budget stops it; meshopt_simplify then deletes "
                 "disjoint leaf quads whole). Default 0.01 (gltfpack 0.18's limit)."),
  };
  t.compute = [](ComputeContext& c) {
    auto mesh = c.requireInput<Mesh>("mesh");
    auto budget = c.input<Table>("budget");
    double target = c.getFloat("target_bytes");
    const std::string pointer = c.getString("budget_pointer");
    if (target <= 0) {
      if (!budget) throw ParamError("target_bytes", "is 0 and the budget input is not connected: nothing gives the byte budget");
      target = resolveBudgetPointer(budget->data, pointer);
    }
    const std::string mode = c.getString("mode");
    auto r = eval::meshoptToBytes(*mesh, mode == "sloppy" ? eval::MeshoptMode::Sloppy : eval::MeshoptMode::Simplify,
                                  size_t(std::floor(target)), c.interrupter(),
                                  float(c.getFloat("max_error")));
    if (!r.budgetMet)
      c.log().warn("meshopt " + mode + " cannot reach " + std::to_string(r.targetBytes) + " bytes: smallest result " +
                   std::to_string(r.bytes) + " bytes (" + std::to_string(r.trianglesOut) + " of " +
                   std::to_string(r.trianglesIn) + " triangles)");
    auto stats = std::make_shared<Table>();
    auto& j = stats->data;
    j["mode"] = mode;
    j["max_error"] = c.getFloat("max_error");
    j["triangles_in"] = r.trianglesIn;
    j["vertices_in"] = r.verticesIn;
    j["bytes_in"] = r.bytesIn;
    j["triangles_out"] = r.trianglesOut;
    j["vertices_out"] = r.verticesOut;
    j["bytes"] = r.bytes;
    j["target_bytes"] = r.targetBytes;
    j["budget_met"] = r.budgetMet;
    j["face_fraction"] = r.trianglesIn ? double(r.trianglesOut) / double(r.trianglesIn) : 0.0;
    j["target_triangles"] = r.targetTriangles;
    j["minimum_triangles"] = r.minimumTriangles;
    j["minimum_bytes"] = r.minimumBytes;
    j["error_relative"] = r.relativeError;
    j["error"] = r.absoluteError;
    j["meshopt_calls"] = r.calls;
    j["dropped_degenerate"] = r.droppedDegenerate;
    if (budget && c.getFloat("target_bytes") <= 0) j["budget_pointer"] = pointer;
    c.output("mesh", std::shared_ptr<const Mesh>(std::make_shared<Mesh>(std::move(r.mesh))));
    c.output("stats", std::shared_ptr<const Table>(std::move(stats)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeMeshoptSimplifyNodeType());

}  // namespace lodgraph
