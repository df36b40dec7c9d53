// MeshoptSimplify: the mesh-only baseline of the evaluation (issue 8): the whole input simplified with
// meshoptimizer to a byte budget (algorithm: eval/meshopt_baseline.hpp).
#pragma once
#include <string>

#include <nlohmann/json.hpp>

#include "lodgraph/node.hpp"

namespace lodgraph {
NodeType makeMeshoptSimplifyNodeType();
// Resolves a JSON pointer in `doc`, where a "-" token selects the last element of an array (RFC 6901 gives
// "-" no value when reading; here it means "the level just appended" of a folded manifest). Throws
// InputError naming the pointer when it does not resolve to a non-negative number.
double resolveBudgetPointer(const nlohmann::json& doc, const std::string& pointer);
}  // namespace lodgraph
