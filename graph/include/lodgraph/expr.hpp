// ${...} expressions in graph files.
//
// A string "${expr}" that is exactly one expression evaluates to a typed value (number, string or
// bool); "${a}_${b}.ply" interpolates each expression as text. Expressions: numbers, 'strings',
// true/false, variable names, + - * / % ^ (power), unary -, comparisons (== != < <= > >=),
// && || !, c ? a : b, and the functions min max floor ceil round abs sqrt pow log2 int str.
// String + anything concatenates.
#pragma once
#include <map>
#include <string>

#include <nlohmann/json.hpp>

namespace lodgraph {

using VarMap = std::map<std::string, nlohmann::json>;

struct ExprError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Evaluates one expression. Throws ExprError("unknown variable 'x'" / "syntax error at ...").
nlohmann::json evalExpr(const std::string& expr, const VarMap& vars);
// Substitutes every ${...} in s. If s is exactly "${expr}", returns the typed result.
nlohmann::json substitute(const std::string& s, const VarMap& vars);
// Recursively substitutes in all strings of a JSON value.
nlohmann::json substituteAll(const nlohmann::json& v, const VarMap& vars);
// Text form of a value for interpolation (integers without ".0").
std::string exprToString(const nlohmann::json& v);

}  // namespace lodgraph
