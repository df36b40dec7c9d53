// Graph files: parse, expand repeat blocks, validate everything before anything runs.
#include "lodgraph/graph.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>

namespace lodgraph {

namespace {

std::string escapePtr(const std::string& k) {
  std::string r;
  for (char c : k) {
    if (c == '~') r += "~0";
    else if (c == '/') r += "~1";
    else r += c;
  }
  return r;
}

size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> d(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) d[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t prev = d[0];
    d[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      size_t cur = d[j];
      d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0 : 1)});
      prev = cur;
    }
  }
  return d[b.size()];
}

std::string suggest(const std::string& name, const std::vector<std::string>& options) {
  std::string best;
  size_t bestD = std::max<size_t>(2, name.size() / 3) + 1;
  for (auto& o : options) {
    size_t d = editDistance(name, o);
    if (d < bestD) {
      bestD = d;
      best = o;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

std::string listNames(const std::vector<std::string>& v) {
  std::string r;
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", " : "") + v[i];
  return r.empty() ? "none" : r;
}

std::string typeName(const Json& v) {
  if (v.is_string()) return "string \"" + v.get<std::string>() + "\"";
  if (v.is_boolean()) return std::string("bool ") + (v.get<bool>() ? "true" : "false");
  if (v.is_number()) return "number " + v.dump();
  if (v.is_null()) return "null";
  if (v.is_array()) return "array";
  return "object";
}

std::string fmtNum(double d) {
  std::ostringstream os;
  os.precision(15);
  os << d;
  return os.str();
}

std::string rangeText(const ParamSpec& s) {
  std::string r;
  bool lo = std::isfinite(s.minValue), hi = std::isfinite(s.maxValue);
  if (lo && hi) r = std::string(s.minExclusive ? "in (" : "in [") + fmtNum(s.minValue) + ", " + fmtNum(s.maxValue) + "]";
  else if (lo) r = std::string(s.minExclusive ? "> " : ">= ") + fmtNum(s.minValue);
  else if (hi) r = "<= " + fmtNum(s.maxValue);
  return r;
}

struct Builder {
  std::vector<Diagnostic> diags;
  std::set<std::string> seen;
  void err(const std::string& ptr, const std::string& msg) {
    if (seen.insert(ptr + "\n" + msg).second) diags.push_back({ptr, msg});
  }
};

// True if s is valid UTF-8 (nlohmann's own test: dump() throws type_error 316 otherwise). A --set
// value with invalid UTF-8 escaped parseGraph as a nlohmann exception (found by fuzz_graph).
bool validUtf8(const std::string& s) {
  try {
    (void)Json(s).dump();
    return true;
  } catch (const Json::type_error&) {
    return false;
  }
}

Json parseOverride(const std::string& v) {
  try {
    Json j = Json::parse(v);
    if (j.is_number() || j.is_boolean()) return j;
  } catch (...) {
  }
  return v;
}

}  // namespace

Json checkParam(const ParamSpec& spec, const Json& v, std::string& error) {
  std::string unit = spec.unit.empty() ? "" : " (" + spec.unit + ")";
  switch (spec.type) {
    case ParamType::Bool:
      if (!v.is_boolean()) { error = "expected a bool, got " + typeName(v); return {}; }
      return v;
    case ParamType::Int:
    case ParamType::Float: {
      const bool isInt = spec.type == ParamType::Int;
      std::string want = std::string(isInt ? "an int" : "a float");
      std::string rng = rangeText(spec);
      if (!v.is_number() || (isInt && v.is_number_float() && v.get<double>() != std::floor(v.get<double>()))) {
        error = "expected " + want + (rng.empty() ? "" : " " + rng) + unit + ", got " + typeName(v);
        return {};
      }
      double d = v.get<double>();
      bool bad = !std::isfinite(d) || d > spec.maxValue || (spec.minExclusive ? d <= spec.minValue : d < spec.minValue);
      if (isInt && std::fabs(d) > 9.007199254740992e15) bad = true;
      if (bad) {
        error = "out of range: expected " + want + " " + (rng.empty() ? "finite" : rng) + unit + ", got " + v.dump();
        return {};
      }
      return isInt ? Json(int64_t(d)) : Json(d);
    }
    case ParamType::String:
    case ParamType::File:
    case ParamType::Path:
      if (!v.is_string()) { error = std::string("expected a ") + toString(spec.type) + " string, got " + typeName(v); return {}; }
      // An empty path means "unset"; allowed only where the param's default is empty (optional files).
      if (spec.type != ParamType::String && v.get<std::string>().empty() && spec.defaultValue != Json("")) {
        error = "expected a non-empty path";
        return {};
      }
      return v;
    case ParamType::Enum: {
      if (!v.is_string() || std::find(spec.enumValues.begin(), spec.enumValues.end(), v.get<std::string>()) == spec.enumValues.end()) {
        error = "expected one of " + listNames(spec.enumValues) + ", got " + typeName(v);
        if (v.is_string()) error += suggest(v.get<std::string>(), spec.enumValues);
        return {};
      }
      return v;
    }
    case ParamType::Vec3: {
      if (!v.is_array() || v.size() != 3 || !std::all_of(v.begin(), v.end(), [](const Json& x) { return x.is_number(); })) {
        error = "expected [x, y, z] (3 numbers), got " + typeName(v);
        return {};
      }
      Json r = Json::array();
      for (auto& x : v) r.push_back(x.get<double>());
      return r;
    }
  }
  error = "unknown param type";
  return {};
}

const NodeInstance* Graph::find(const std::string& id) const {
  auto it = index.find(id);
  return it == index.end() ? nullptr : &nodes[it->second];
}

std::vector<std::vector<size_t>> Graph::consumers() const {
  std::vector<std::vector<size_t>> c(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) {
    std::set<size_t> ups;
    for (auto& [port, ref] : nodes[i].inputs) ups.insert(index.at(ref.node));
    for (size_t u : ups) c[u].push_back(i);
  }
  return c;
}

namespace {

struct RawNode {
  std::string id;          // expanded id
  std::string pointer;     // definition pointer
  std::string instance;    // "" or "lod[k=2]"
  const Json* def = nullptr;
  VarMap vars;
  std::string blockPrefix;               // "lod2/" inside a repeat instance
  std::set<std::string> localNames;      // node names local to the block
};

void evalVars(const Json& src, const std::string& ptr, VarMap& vars, Builder& b) {
  // Variables may reference each other: evaluate in passes until stable.
  std::map<std::string, Json> pending;
  for (auto& [k, v] : src.items()) pending[k] = v;
  for (int pass = 0; pass < 16 && !pending.empty(); ++pass) {
    bool progress = false;
    for (auto it = pending.begin(); it != pending.end();) {
      try {
        vars[it->first] = substituteAll(it->second, vars);
        it = pending.erase(it);
        progress = true;
      } catch (const ExprError&) {
        ++it;
      }
    }
    if (!progress) break;
  }
  for (auto& [k, v] : pending) {
    try {
      substituteAll(v, vars);
    } catch (const ExprError& e) {
      b.err(ptr + "/" + escapePtr(k), e.what());
    }
  }
}

bool validId(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

}  // namespace

Graph parseGraph(const std::string& text, const std::string& file, const std::map<std::string, std::string>& overrides,
                 const NodeRegistry& registry) {
  Builder b;
  Json doc;
  // "file:line:col" of a byte offset.
  auto locate = [&](size_t off) {
    off = std::min(off, text.size());
    int line = 1, col = 1;
    for (size_t i = 0; i < off; ++i) {
      if (text[i] == '\n') { ++line; col = 1; } else ++col;
    }
    return (file.empty() ? std::string("<graph>") : file) + ":" + std::to_string(line) + ":" + std::to_string(col);
  };
  // Nesting is bounded before parsing: the document is copied and walked recursively later, and a
  // graph never needs more than a few levels (100k '[' would overflow the stack).
  {
    constexpr int kMaxDepth = 256;
    int depth = 0;
    bool inString = false;
    for (size_t i = 0; i < text.size(); ++i) {
      char ch = text[i];
      if (inString) {
        if (ch == '\\') ++i;
        else if (ch == '"') inString = false;
      } else if (ch == '"') inString = true;
      else if (ch == '[' || ch == '{') {
        if (++depth > kMaxDepth)
          throw ValidationError({{"", "malformed JSON at " + locate(i) + ": nesting deeper than " + std::to_string(kMaxDepth) + " levels"}}, file);
      } else if (ch == ']' || ch == '}') --depth;
    }
  }
  try {
    doc = Json::parse(text);
  } catch (const Json::parse_error& e) {
    std::string what = e.what();
    auto p = what.find("parse error");
    throw ValidationError({{"", "malformed JSON at " + locate(e.byte ? e.byte - 1 : 0) + ": " + (p == std::string::npos ? what : what.substr(p))}}, file);
  } catch (const Json::exception& e) {
    // E.g. out_of_range 406 "number overflow parsing '1e400'": no byte offset; locate the token.
    std::string what = e.what();
    size_t off = 0;
    auto q1 = what.find('\''), q2 = what.rfind('\'');
    if (q1 != std::string::npos && q2 > q1 + 1) {
      auto at = text.find(what.substr(q1 + 1, q2 - q1 - 1));
      if (at != std::string::npos) off = at;
    }
    auto p = what.find("] ");
    throw ValidationError({{"", "malformed JSON at " + locate(off) + ": " + (p == std::string::npos ? what : what.substr(p + 2))}}, file);
  }
  if (!doc.is_object()) throw ValidationError({{"", "a graph file must be a JSON object"}}, file);
  static const std::set<std::string> topKeys = {"version", "vars", "nodes", "repeat", "description"};
  for (auto& [k, v] : doc.items())
    if (!topKeys.count(k))
      b.err("/" + escapePtr(k), "unknown key '" + k + "'" + suggest(k, {topKeys.begin(), topKeys.end()}) +
                                    "; expected version, vars, nodes, repeat, description");
  if (!doc.contains("version")) b.err("/version", "missing format version (expected \"version\": 1)");
  else if (!doc["version"].is_number_integer() || doc["version"].get<int64_t>() != kGraphFormatVersion)
    b.err("/version", "unsupported format version " + doc["version"].dump() + " (this lodgraph reads version " +
                          std::to_string(kGraphFormatVersion) + ")");
  if (!b.diags.empty()) throw ValidationError(b.diags, file);

  Graph g;
  g.file = file;
  VarMap vars;
  vars["graph_dir"] = file.empty() ? std::string(".")
                                   : std::filesystem::absolute(file).parent_path().lexically_normal().string();
  Json varsDoc = doc.value("vars", Json::object());
  if (!varsDoc.is_object()) b.err("/vars", "expected an object of variables");
  else {
    Json merged = varsDoc;
    for (auto& [k, v] : overrides) {
      if (!varsDoc.contains(k)) {
        std::vector<std::string> names;
        for (auto& [n, x] : varsDoc.items()) names.push_back(n);
        b.err("/vars", "--set " + k + ": no variable '" + k + "' in the graph" + suggest(k, names) +
                           " (variables: " + listNames(names) + ")");
        continue;
      }
      if (!validUtf8(v)) {
        b.err("/vars/" + escapePtr(k), "--set " + k + ": the value is not valid UTF-8");
        continue;
      }
      merged[k] = parseOverride(v);
    }
    for (auto& [k, v] : merged.items())
      if (!(v.is_string() || v.is_number() || v.is_boolean())) b.err("/vars/" + escapePtr(k), "expected a string, number or bool");
    evalVars(merged, "/vars", vars, b);
  }
  g.vars = vars;

  // ---- collect raw nodes (top-level and expanded repeat instances) ----
  std::vector<RawNode> raws;
  std::set<std::string> ids;
  static const Json kNoNodes = Json::object();
  const Json& nodesDoc = doc.contains("nodes") ? doc["nodes"] : kNoNodes;
  if (!nodesDoc.is_object()) b.err("/nodes", "expected an object {id: {type, params, inputs}}");
  else
    for (auto& [id, def] : nodesDoc.items()) {
      std::string ptr = "/nodes/" + escapePtr(id);
      if (!validId(id)) { b.err(ptr, "invalid node id '" + id + "' (use letters, digits, '_' and '-')"); continue; }
      RawNode r;
      r.id = id;
      r.pointer = ptr;
      r.def = &def;
      r.vars = vars;
      ids.insert(r.id);
      raws.push_back(std::move(r));
    }
  Json repeatDoc = doc.value("repeat", Json::object());
  if (!repeatDoc.is_object()) b.err("/repeat", "expected an object of repeat blocks");
  else
    for (auto& [name, blk] : repeatDoc.items()) {
      std::string bptr = "/repeat/" + escapePtr(name);
      if (!validId(name)) { b.err(bptr, "invalid block name '" + name + "'"); continue; }
      if (!blk.is_object()) { b.err(bptr, "expected {count, index, vars, carry, nodes}"); continue; }
      static const std::set<std::string> blkKeys = {"count", "index", "vars", "carry", "nodes", "description"};
      for (auto& [k, v] : blk.items())
        if (!blkKeys.count(k)) b.err(bptr + "/" + escapePtr(k), "unknown key '" + k + "'" + suggest(k, {blkKeys.begin(), blkKeys.end()}));
      int64_t count = 0;
      try {
        Json c = substituteAll(blk.value("count", Json()), vars);
        if (!c.is_number_integer() || c.get<int64_t>() < 0 || c.get<int64_t>() > 4096) {
          b.err(bptr + "/count", "expected an int in [0, 4096], got " + typeName(c));
          continue;
        }
        count = c.get<int64_t>();
      } catch (const ExprError& e) {
        b.err(bptr + "/count", e.what());
        continue;
      }
      if (blk.contains("index") && !blk["index"].is_string()) {
        b.err(bptr + "/index", "expected a variable name (string), got " + typeName(blk["index"]));
        continue;
      }
      const std::string index = blk.value("index", std::string("i"));
      static const Json kEmpty = Json::object();
      const Json& bnodes = blk.contains("nodes") ? blk["nodes"] : kEmpty;  // raws point into the document
      if (!bnodes.is_object()) { b.err(bptr + "/nodes", "expected an object of nodes"); continue; }
      std::set<std::string> local;
      for (auto& [id, def] : bnodes.items()) local.insert(id);
      Json carry = blk.value("carry", Json::object());
      for (int64_t k = 0; k < count; ++k) {
        VarMap iv = vars;
        iv[index] = k;
        std::string prefix = name + std::to_string(k) + "/";
        std::string prevPrefix = name + std::to_string(k - 1) + "/";
        if (blk.contains("vars")) evalVars(blk["vars"], bptr + "/vars", iv, b);
        if (!carry.is_object()) b.err(bptr + "/carry", "expected {name: {init, next}}");
        else
          for (auto& [cv, spec] : carry.items()) {
            std::string cptr = bptr + "/carry/" + escapePtr(cv);
            if (!spec.is_object() || !spec.contains("init") || !spec.contains("next") || !spec["init"].is_string() ||
                !spec["next"].is_string()) {
              b.err(cptr, "expected {\"init\": \"node.port\", \"next\": \"localnode.port\"}");
              continue;
            }
            try {
              if (k == 0) iv[cv] = substitute(spec["init"].get<std::string>(), iv);
              else {
                std::string nx = exprToString(substitute(spec["next"].get<std::string>(), iv));
                auto dot = nx.rfind('.');
                std::string nn = dot == std::string::npos ? nx : nx.substr(0, dot);
                if (!local.count(nn)) {
                  b.err(cptr + "/next", "'" + nx + "' must name a node of this block (" + listNames({local.begin(), local.end()}) + ")");
                  continue;
                }
                iv[cv] = prevPrefix + nx;
              }
            } catch (const ExprError& e) {
              b.err(cptr, e.what());
            }
          }
        for (auto& [id, def] : bnodes.items()) {
          std::string ptr = bptr + "/nodes/" + escapePtr(id);
          if (!validId(id)) { b.err(ptr, "invalid node id '" + id + "'"); continue; }
          RawNode r;
          r.id = prefix + id;
          r.pointer = ptr;
          r.instance = name + "[" + index + "=" + std::to_string(k) + "]";
          r.def = &def;
          r.vars = iv;
          r.blockPrefix = prefix;
          r.localNames = local;
          ids.insert(r.id);
          raws.push_back(std::move(r));
        }
      }
    }

  // ---- validate each node ----
  std::vector<NodeInstance> nodes;
  std::map<std::string, size_t> idx;
  std::vector<std::map<std::string, std::string>> rawRefs;  // port -> "node.port" (expanded)
  std::vector<std::string> typeNames;
  for (auto* t : registry.all()) typeNames.push_back(t->name);
  for (auto& r : raws) {
    const Json& def = *r.def;
    auto note = [&](const std::string& m) { return r.instance.empty() ? m : m + " (in " + r.id + ")"; };
    if (!def.is_object()) { b.err(r.pointer, note("expected {\"type\": ..., \"params\": {...}, \"inputs\": {...}}")); continue; }
    static const std::set<std::string> nodeKeys = {"type", "params", "inputs", "description"};
    for (auto& [k, v] : def.items())
      if (!nodeKeys.count(k)) b.err(r.pointer + "/" + escapePtr(k), note("unknown key '" + k + "'" + suggest(k, {nodeKeys.begin(), nodeKeys.end()}) + "; expected type, params, inputs, description"));
    if (!def.contains("type") || !def["type"].is_string()) { b.err(r.pointer + "/type", note("missing node type (a string)")); continue; }
    std::string tname = def["type"].get<std::string>();
    const NodeType* type = registry.find(tname);
    if (!type) {
      b.err(r.pointer + "/type", note("unknown node type '" + tname + "'" + suggest(tname, typeNames) + " (see `lodgraph nodes`)"));
      continue;
    }
    NodeInstance n;
    n.id = r.id;
    n.pointer = r.pointer;
    n.instance = r.instance;
    n.type = type;
    n.params = Json::object();
    std::vector<std::string> pnames;
    for (auto& p : type->params) pnames.push_back(p.name);
    Json params = def.value("params", Json::object());
    if (!params.is_object()) b.err(r.pointer + "/params", note("expected an object"));
    else {
      for (auto& [k, v] : params.items()) {
        std::string pptr = r.pointer + "/params/" + escapePtr(k);
        const ParamSpec* spec = type->param(k);
        if (!spec) {
          b.err(pptr, note("unknown param '" + k + "' for " + tname + suggest(k, pnames) + " (params: " + listNames(pnames) + ")"));
          continue;
        }
        Json val;
        try {
          val = substituteAll(v, r.vars);
        } catch (const ExprError& e) {
          b.err(pptr, note(e.what()));
          continue;
        }
        std::string e;
        Json c = checkParam(*spec, val, e);
        if (!e.empty()) { b.err(pptr, note(e)); continue; }
        n.params[k] = c;
      }
      for (auto& spec : type->params) {
        if (n.params.contains(spec.name) || params.contains(spec.name)) continue;
        if (spec.required())
          b.err(r.pointer + "/params", note("missing required param '" + spec.name + "' (" + toString(spec.type) +
                                            (spec.unit.empty() ? "" : ", " + spec.unit) + "): " + spec.doc));
        else {
          std::string e;
          n.params[spec.name] = checkParam(spec, spec.defaultValue, e);
        }
      }
      // File params must exist before anything runs.
      for (auto& spec : type->params)
        if (spec.type == ParamType::File && n.params.contains(spec.name) && n.params[spec.name].is_string() &&
            !n.params[spec.name].get<std::string>().empty()) {
          std::string path = n.params[spec.name].get<std::string>();
          std::error_code ec;
          if (!std::filesystem::is_regular_file(path, ec))
            b.err(r.pointer + "/params/" + escapePtr(spec.name), note("file not found: " + path));
        }
      if (type->validate && b.diags.empty()) {
        try {
          type->validate(n.params);
        } catch (const Error& e) {
          b.err(r.pointer + (e.where().empty() ? "" : "/" + e.where()), note(e.what()));
        } catch (const std::exception& e) {
          b.err(r.pointer + "/params", note(e.what()));
        }
      }
    }
    std::map<std::string, std::string> refs;
    Json inputs = def.value("inputs", Json::object());
    std::vector<std::string> inames;
    for (auto& p : type->inputs) inames.push_back(p.name);
    if (!inputs.is_object()) b.err(r.pointer + "/inputs", note("expected an object {port: \"node.port\"}"));
    else {
      for (auto& [port, ref] : inputs.items()) {
        std::string iptr = r.pointer + "/inputs/" + escapePtr(port);
        if (!type->input(port)) {
          b.err(iptr, note("unknown input port '" + port + "' for " + tname + suggest(port, inames) + " (inputs: " + listNames(inames) + ")"));
          continue;
        }
        Json s;
        try {
          s = substituteAll(ref, r.vars);
        } catch (const ExprError& e) {
          b.err(iptr, note(e.what()));
          continue;
        }
        if (!s.is_string() || s.get<std::string>().find('.') == std::string::npos) {
          b.err(iptr, note("expected \"node.port\", got " + typeName(s)));
          continue;
        }
        std::string full = s.get<std::string>();
        auto dot = full.rfind('.');
        std::string nn = full.substr(0, dot), pp = full.substr(dot + 1);
        if (!r.blockPrefix.empty() && r.localNames.count(nn)) nn = r.blockPrefix + nn;
        refs[port] = nn + "." + pp;
      }
      for (auto& p : type->inputs)
        if (!p.optional && !inputs.contains(p.name))
          b.err(r.pointer + "/inputs", note("missing required input '" + p.name + "' (" + p.type + "): " + p.doc));
    }
    idx[n.id] = nodes.size();
    nodes.push_back(std::move(n));
    rawRefs.push_back(std::move(refs));
  }

  // ---- resolve references and check port types ----
  std::vector<std::string> allIds;
  for (auto& n : nodes) allIds.push_back(n.id);
  for (size_t i = 0; i < nodes.size(); ++i) {
    auto& n = nodes[i];
    auto note = [&](const std::string& m) { return n.instance.empty() ? m : m + " (in " + n.id + ")"; };
    for (auto& [port, full] : rawRefs[i]) {
      std::string iptr = n.pointer + "/inputs/" + escapePtr(port);
      auto dot = full.rfind('.');
      std::string nn = full.substr(0, dot), pp = full.substr(dot + 1);
      auto it = idx.find(nn);
      if (it == idx.end()) {
        b.err(iptr, note(ids.count(nn) ? "'" + nn + "' is invalid (see its own error)" : "unknown node '" + nn + "'" + suggest(nn, allIds)));
        continue;
      }
      const NodeInstance& up = nodes[it->second];
      const PortSpec* out = up.type->output(pp);
      if (!out) {
        std::vector<std::string> onames;
        for (auto& o : up.type->outputs) onames.push_back(o.name);
        b.err(iptr, note("node '" + nn + "' (" + up.type->name + ") has no output port '" + pp + "'" + suggest(pp, onames) + " (outputs: " + listNames(onames) + ")"));
        continue;
      }
      const PortSpec* in = n.type->input(port);
      if (out->type != in->type) {
        b.err(iptr, note("type mismatch: input '" + port + "' of " + n.type->name + " expects " + in->type + ", but '" + nn + "." + pp + "' is " + out->type));
        continue;
      }
      n.inputs[port] = {nn, pp};
    }
  }
  if (!b.diags.empty()) throw ValidationError(b.diags, file);

  // ---- topological sort (Kahn, stable by definition order); report a cycle if any ----
  size_t N = nodes.size();
  std::vector<std::vector<size_t>> down(N);
  std::vector<int> indeg(N, 0);
  for (size_t i = 0; i < N; ++i) {
    std::set<size_t> ups;
    for (auto& [p, ref] : nodes[i].inputs) ups.insert(idx[ref.node]);
    for (size_t u : ups) {
      down[u].push_back(i);
      ++indeg[i];
    }
  }
  std::vector<size_t> order;
  std::set<size_t> ready;
  for (size_t i = 0; i < N; ++i)
    if (!indeg[i]) ready.insert(i);
  while (!ready.empty()) {
    size_t u = *ready.begin();
    ready.erase(ready.begin());
    order.push_back(u);
    for (size_t v : down[u])
      if (--indeg[v] == 0) ready.insert(v);
  }
  if (order.size() != N) {
    // Find one cycle among the remaining nodes by walking upstream edges.
    size_t start = 0;
    while (indeg[start] == 0) ++start;
    std::vector<size_t> path;
    std::map<size_t, size_t> pos;
    size_t cur = start;
    while (!pos.count(cur)) {
      pos[cur] = path.size();
      path.push_back(cur);
      size_t next = cur;
      for (auto& [p, ref] : nodes[cur].inputs) {
        size_t u = idx[ref.node];
        if (indeg[u] > 0) { next = u; break; }
      }
      cur = next;
    }
    std::vector<size_t> cyc(path.begin() + pos[cur], path.end());
    std::reverse(cyc.begin(), cyc.end());  // in data-flow order
    std::string msg = "cycle: ";
    for (size_t c : cyc) msg += nodes[c].id + " -> ";
    msg += nodes[cyc.front()].id;
    throw ValidationError({{nodes[cyc.front()].pointer, msg}}, file);
  }
  for (size_t i : order) {
    g.index[nodes[i].id] = g.nodes.size();
    g.nodes.push_back(std::move(nodes[i]));
  }
  return g;
}

Graph loadGraph(const std::string& path, const std::map<std::string, std::string>& overrides, const NodeRegistry& registry) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw ValidationError({{"", "cannot read graph file: it is a directory"}}, path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ValidationError({{"", "cannot read graph file"}}, path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parseGraph(ss.str(), path, overrides, registry);
}

}  // namespace lodgraph
