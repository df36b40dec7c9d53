// ${...} expression evaluator for graph files (see expr.hpp for the language).
#include "lodgraph/expr.hpp"

#include <cmath>
#include <cstring>
#include <sstream>

namespace lodgraph {

using nlohmann::json;

std::string exprToString(const json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number_integer()) return std::to_string(v.get<int64_t>());
  if (v.is_number_unsigned()) return std::to_string(v.get<uint64_t>());
  if (v.is_number_float()) {
    double d = v.get<double>();
    if (std::isfinite(d) && d == std::floor(d) && std::fabs(d) < 1e15) return std::to_string(int64_t(d));
    std::ostringstream os;
    os.precision(17);
    os << d;
    return os.str();
  }
  return v.dump();
}

namespace {

struct Parser {
  const std::string& s;
  const VarMap& vars;
  size_t i = 0;
  // Recursion depth of ternary()/unary(): a recursive-descent parser would otherwise overflow the
  // stack on "((((...", "----..." or "a?b:c?d:..." thousands deep (found by fuzz_graph).
  int depth = 0;
  static constexpr int kMaxDepth = 256;
  struct Nest {
    Parser& p;
    explicit Nest(Parser& q) : p(q) {
      if (++p.depth > kMaxDepth) p.fail("expression nested more than " + std::to_string(kMaxDepth) + " levels deep");
    }
    ~Nest() { --p.depth; }
  };

  [[noreturn]] void fail(const std::string& what) const {
    throw ExprError(what + " in '${" + s + "}' at column " + std::to_string(i + 1));
  }
  void ws() {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  }
  bool eat(const char* tok) {
    ws();
    size_t n = std::strlen(tok);
    if (s.compare(i, n, tok) == 0) {
      // Don't split "<=" into "<" "=" etc.
      if (n == 1 && (tok[0] == '<' || tok[0] == '>' || tok[0] == '=' || tok[0] == '!') && i + 1 < s.size() && s[i + 1] == '=')
        return false;
      i += n;
      return true;
    }
    return false;
  }
  static double num(const json& v, const char* op) {
    if (v.is_number()) return v.get<double>();
    if (v.is_boolean()) return v.get<bool>() ? 1 : 0;
    throw ExprError(std::string("operator '") + op + "' needs numbers, got " + v.dump());
  }
  static bool truthy(const json& v) {
    if (v.is_boolean()) return v.get<bool>();
    if (v.is_number()) return v.get<double>() != 0;
    if (v.is_string()) return !v.get<std::string>().empty();
    return !v.is_null();
  }
  static json mkNum(double d) {
    if (std::isfinite(d) && d == std::floor(d) && std::fabs(d) < 9e15) return json(int64_t(d));
    return json(d);
  }

  json parse() {
    json v = ternary();
    ws();
    if (i != s.size()) fail("unexpected '" + s.substr(i) + "'");
    return v;
  }
  json ternary() {
    Nest nest(*this);
    json c = orExpr();
    if (eat("?")) {
      json a = ternary();
      if (!eat(":")) fail("expected ':'");
      json b = ternary();
      return truthy(c) ? a : b;
    }
    return c;
  }
  json orExpr() {
    json a = andExpr();
    while (eat("||")) {
      json b = andExpr();
      a = truthy(a) || truthy(b);
    }
    return a;
  }
  json andExpr() {
    json a = cmp();
    while (eat("&&")) {
      json b = cmp();
      a = truthy(a) && truthy(b);
    }
    return a;
  }
  json cmp() {
    json a = add();
    for (;;) {
      const char* ops[] = {"==", "!=", "<=", ">=", "<", ">"};
      const char* op = nullptr;
      for (auto o : ops)
        if (eat(o)) { op = o; break; }
      if (!op) return a;
      json b = add();
      bool r;
      if (a.is_string() || b.is_string()) {
        std::string x = exprToString(a), y = exprToString(b);
        r = !std::strcmp(op, "==") ? x == y : !std::strcmp(op, "!=") ? x != y : !std::strcmp(op, "<") ? x < y
          : !std::strcmp(op, "<=") ? x <= y : !std::strcmp(op, ">") ? x > y : x >= y;
      } else {
        double x = num(a, op), y = num(b, op);
        r = !std::strcmp(op, "==") ? x == y : !std::strcmp(op, "!=") ? x != y : !std::strcmp(op, "<") ? x < y
          : !std::strcmp(op, "<=") ? x <= y : !std::strcmp(op, ">") ? x > y : x >= y;
      }
      a = r;
    }
  }
  json add() {
    json a = mul();
    for (;;) {
      if (eat("+")) {
        json b = mul();
        if (a.is_string() || b.is_string()) a = exprToString(a) + exprToString(b);
        else a = mkNum(num(a, "+") + num(b, "+"));
      } else if (eat("-")) {
        json b = mul();
        a = mkNum(num(a, "-") - num(b, "-"));
      } else {
        return a;
      }
    }
  }
  json mul() {
    json a = unary();
    for (;;) {
      if (eat("*")) a = mkNum(num(a, "*") * num(unary(), "*"));
      else if (eat("/")) {
        double d = num(unary(), "/");
        if (d == 0) fail("division by zero");
        a = json(num(a, "/") / d);
        if (a.get<double>() == std::floor(a.get<double>())) a = mkNum(a.get<double>());
      } else if (eat("%")) {
        double d = num(unary(), "%");
        if (d == 0) fail("division by zero");
        a = mkNum(std::fmod(num(a, "%"), d));
      } else return a;
    }
  }
  json unary() {
    Nest nest(*this);
    if (eat("-")) return mkNum(-num(unary(), "-"));
    if (eat("!")) return !truthy(unary());
    return power();
  }
  json power() {
    json a = primary();
    if (eat("^")) {
      json b = unary();  // right associative
      return mkNum(std::pow(num(a, "^"), num(b, "^")));
    }
    return a;
  }
  json primary() {
    ws();
    if (i >= s.size()) fail("unexpected end");
    char c = s[i];
    if (c == '(') {
      ++i;
      json v = ternary();
      if (!eat(")")) fail("expected ')'");
      return v;
    }
    if (c == '\'' || c == '"') {
      char q = c;
      size_t j = s.find(q, i + 1);
      if (j == std::string::npos) fail("unterminated string");
      json v = s.substr(i + 1, j - i - 1);
      i = j + 1;
      return v;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '.') {
      size_t end = i;
      bool isFloat = false;
      while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.' || s[end] == 'e' || s[end] == 'E' ||
                                ((s[end] == '-' || s[end] == '+') && end > i && (s[end - 1] == 'e' || s[end - 1] == 'E')))) {
        if (s[end] == '.' || s[end] == 'e' || s[end] == 'E') isFloat = true;
        ++end;
      }
      std::string t = s.substr(i, end - i);
      i = end;
      try {
        if (isFloat) return json(std::stod(t));
        return json(int64_t(std::stoll(t)));
      } catch (...) {
        fail("bad number '" + t + "'");
      }
    }
    if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      size_t end = i;
      while (end < s.size() && (std::isalnum(static_cast<unsigned char>(s[end])) || s[end] == '_')) ++end;
      std::string name = s.substr(i, end - i);
      i = end;
      if (name == "true") return true;
      if (name == "false") return false;
      ws();
      if (i < s.size() && s[i] == '(') {
        ++i;
        std::vector<json> args;
        ws();
        if (!eat(")")) {
          do args.push_back(ternary());
          while (eat(","));
          if (!eat(")")) fail("expected ')'");
        }
        return call(name, args);
      }
      auto it = vars.find(name);
      if (it == vars.end()) throw ExprError("unresolved variable '${" + name + "}'");
      return it->second;
    }
    fail(std::string("unexpected '") + c + "'");
  }
  json call(const std::string& f, const std::vector<json>& a) {
    auto need = [&](size_t n) {
      if (a.size() != n) fail(f + "() takes " + std::to_string(n) + " argument(s)");
    };
    if (f == "min" || f == "max") {
      if (a.empty()) fail(f + "() needs arguments");
      double r = num(a[0], f.c_str());
      for (auto& x : a) r = f == "min" ? std::min(r, num(x, f.c_str())) : std::max(r, num(x, f.c_str()));
      return mkNum(r);
    }
    if (f == "str") { need(1); return exprToString(a[0]); }
    if (f == "pow") { need(2); return mkNum(std::pow(num(a[0], "pow"), num(a[1], "pow"))); }
    need(1);
    double x = num(a[0], f.c_str());
    if (f == "floor") return mkNum(std::floor(x));
    if (f == "ceil") return mkNum(std::ceil(x));
    if (f == "round") return mkNum(std::round(x));
    if (f == "abs") return mkNum(std::fabs(x));
    if (f == "sqrt") return json(std::sqrt(x));
    if (f == "log2") return json(std::log2(x));
    if (f == "int") return json(int64_t(x));
    fail("unknown function '" + f + "'");
  }
};

}  // namespace

json evalExpr(const std::string& expr, const VarMap& vars) {
  Parser p{expr, vars};
  return p.parse();
}

json substitute(const std::string& s, const VarMap& vars) {
  if (s.find("${") == std::string::npos) return s;
  // Exactly one expression: typed result.
  if (s.size() >= 3 && s.compare(0, 2, "${") == 0 && s.back() == '}') {
    int depth = 0;
    bool single = true;
    for (size_t k = 2; k + 1 < s.size(); ++k) {
      if (s[k] == '{') ++depth;
      if (s[k] == '}') {
        if (depth == 0) { single = false; break; }
        --depth;
      }
    }
    if (single) return evalExpr(s.substr(2, s.size() - 3), vars);
  }
  std::string out;
  size_t i = 0;
  while (i < s.size()) {
    size_t a = s.find("${", i);
    if (a == std::string::npos) {
      out += s.substr(i);
      break;
    }
    out += s.substr(i, a - i);
    size_t b = s.find('}', a + 2);
    if (b == std::string::npos) throw ExprError("unterminated '${' in '" + s + "'");
    out += exprToString(evalExpr(s.substr(a + 2, b - a - 2), vars));
    i = b + 1;
  }
  return out;
}

json substituteAll(const json& v, const VarMap& vars) {
  if (v.is_string()) return substitute(v.get<std::string>(), vars);
  if (v.is_array()) {
    json r = json::array();
    for (auto& x : v) r.push_back(substituteAll(x, vars));
    return r;
  }
  if (v.is_object()) {
    json r = json::object();
    for (auto& [k, x] : v.items()) r[k] = substituteAll(x, vars);
    return r;
  }
  return v;
}

}  // namespace lodgraph
