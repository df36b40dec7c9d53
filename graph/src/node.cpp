#include "lodgraph/node.hpp"

#include <stdexcept>

#include "lodgraph/data/files.hpp"

namespace lodgraph {


const char* toString(ParamType t) {
  switch (t) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Float: return "float";
    case ParamType::String: return "string";
    case ParamType::Enum: return "enum";
    case ParamType::File: return "file";
    case ParamType::Path: return "path";
    case ParamType::Vec3: return "vec3";
  }
  return "?";
}

const ParamSpec* NodeType::param(const std::string& n) const {
  for (auto& p : params)
    if (p.name == n) return &p;
  return nullptr;
}
const PortSpec* NodeType::input(const std::string& n) const {
  for (auto& p : inputs)
    if (p.name == n) return &p;
  return nullptr;
}
const PortSpec* NodeType::output(const std::string& n) const {
  for (auto& p : outputs)
    if (p.name == n) return &p;
  return nullptr;
}

NodeRegistry& NodeRegistry::instance() {
  static NodeRegistry r;
  return r;
}

void NodeRegistry::add(NodeType t) {
  ValueTypeRegistry::instance();  // registers the core value types on first use
  if (t.name.empty()) throw std::invalid_argument("node type without a name");
  if (types_.count(t.name)) throw std::invalid_argument("node type '" + t.name + "' is already registered");
  if (!t.compute) throw std::invalid_argument("node type '" + t.name + "' has no compute function");
  for (auto* ports : {&t.inputs, &t.outputs})
    for (auto& p : *ports)
      if (!ValueTypeRegistry::instance().find(p.type))
        throw std::invalid_argument("node type '" + t.name + "': port '" + p.name + "' has unknown value type '" +
                                    p.type + "'");
  t.plugin = currentPlugin_;
  std::string name = t.name;
  types_.emplace(name, std::make_unique<NodeType>(std::move(t)));
}

const NodeType* NodeRegistry::find(const std::string& name) const {
  auto it = types_.find(name);
  return it == types_.end() ? nullptr : it->second.get();
}

std::vector<const NodeType*> NodeRegistry::all() const {
  std::vector<const NodeType*> v;
  for (auto& [k, t] : types_) v.push_back(t.get());
  return v;
}

bool registerNode(NodeType t) {
  NodeRegistry::instance().add(std::move(t));
  return true;
}

ParamSpec floatParam(std::string name, Json def, double lo, double hi, std::string unit, std::string doc,
                     bool loExclusive) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Float;
  p.defaultValue = std::move(def);
  p.minValue = lo;
  p.maxValue = hi;
  p.minExclusive = loExclusive;
  p.unit = std::move(unit);
  p.doc = std::move(doc);
  return p;
}
ParamSpec intParam(std::string name, Json def, double lo, double hi, std::string unit, std::string doc) {
  ParamSpec p = floatParam(std::move(name), std::move(def), lo, hi, std::move(unit), std::move(doc));
  p.type = ParamType::Int;
  return p;
}
ParamSpec boolParam(std::string name, bool def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Bool;
  p.defaultValue = def;
  p.doc = std::move(doc);
  return p;
}
ParamSpec stringParam(std::string name, Json def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::String;
  p.defaultValue = std::move(def);
  p.doc = std::move(doc);
  return p;
}
ParamSpec enumParam(std::string name, std::string def, std::vector<std::string> values, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Enum;
  p.defaultValue = std::move(def);
  p.enumValues = std::move(values);
  p.doc = std::move(doc);
  return p;
}
ParamSpec fileParam(std::string name, Json def, std::string doc) {
  ParamSpec p = stringParam(std::move(name), std::move(def), std::move(doc));
  p.type = ParamType::File;
  return p;
}
ParamSpec pathParam(std::string name, Json def, std::string doc) {
  ParamSpec p = stringParam(std::move(name), std::move(def), std::move(doc));
  p.type = ParamType::Path;
  return p;
}

}  // namespace lodgraph
