// Node types: one static table per node type (Mitsuba 3 / Gaffer style).
//
// A node type declares its ports and params once, in a NodeType table. The same table drives
// graph validation, `lodgraph nodes`, the generated docs (nodes/README.md) and the JSON Schema
// (schemas/graph.schema.json). hash() and compute() are separate (Gaffer): the cache key covers the
// node type, its implementation version, the canonical params, the input keys and any external
// state the node reads (file contents for File params automatically, anything else via hashExtra).
#pragma once
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/error.hpp"
#include "lodgraph/hash.hpp"
#include "lodgraph/interrupter.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

using Json = nlohmann::json;

enum class ParamType {
  Bool,
  Int,
  Float,
  String,
  Enum,    // one of enumValues
  File,    // an input file: its *contents* are part of the cache key
  Path,    // an output path or directory: a plain string, not hashed by content
  Vec3,    // [x, y, z] floats
};
const char* toString(ParamType t);

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::Float;
  Json defaultValue;  // null: the param is required
  double minValue = -std::numeric_limits<double>::infinity();
  double maxValue = std::numeric_limits<double>::infinity();
  bool minExclusive = false;  // true: value must be > minValue
  std::vector<std::string> enumValues;
  std::string unit;  // e.g. "world units", "rays", "" (dimensionless)
  std::string doc;
  bool required() const { return defaultValue.is_null(); }
};

struct PortSpec {
  std::string name;
  std::string type;  // a registered ValueType name
  std::string doc;
  bool optional = false;  // inputs only
};

class ComputeContext;
class HashContext;

// Where a node's outputs are kept (as Gaffer's cache policies). Disk (the default): the run's memory tier and the
// disk cache. Memory: memory only (held for the run), never written to the disk cache: for nodes whose compute is
// cheap next to writing and reading their large outputs (the pre-filtering replay, face subsets). Their output
// hashes are content hashes as with Disk, so downstream keys are the same either way; a later run that needs such
// a value recomputes the node from its inputs (reported "computed", reason "not kept on disk (cache policy
// memory)"), and a run that needs nothing downstream of it reports it cached.
enum class CachePolicy { Disk, Memory };

struct NodeType {
  std::string name;      // e.g. "ClassifyMacroSurfaces"
  int version = 1;       // bump when the implementation's results change: invalidates cache entries
  std::string category;  // "io", "mesh", "volume", "export", ...
  std::string doc;       // one paragraph; cite the paper section implemented
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ParamSpec> params;
  // Optional: add external state to the cache key beyond File params (e.g. an MTL file named
  // inside an OBJ, texture contents, an OCIO config cache id). May read input values.
  std::function<void(HashContext&)> hashExtra;
  std::function<void(ComputeContext&)> compute;
  CachePolicy cachePolicy = CachePolicy::Disk;
  // Optional: run while the graph is validated, after params are checked (e.g. cross-param
  // checks). Throw ParamError to report a located problem.
  std::function<void(const Json& params)> validate;
  std::string plugin;  // set by the registry: the plugin file that registered this type, if any

  const ParamSpec* param(const std::string& n) const;
  const PortSpec* input(const std::string& n) const;
  const PortSpec* output(const std::string& n) const;
};

// Logging sink a node may use (warnings are shown and recorded in the run log).
class NodeLog {
 public:
  virtual ~NodeLog() = default;
  virtual void info(const std::string& msg) = 0;
  virtual void warn(const std::string& msg) = 0;
};

// What a node sees while its key is computed.
class HashContext {
 public:
  virtual ~HashContext() = default;
  virtual const Json& params() const = 0;
  // The value on an input port (loads or computes upstream as needed); empty if unconnected.
  virtual Value inputValue(const std::string& port) = 0;
  // Adds a labelled piece of external state; the label is shown when it changes ("why recomputed").
  virtual void addExternal(const std::string& label, const Hash128& h) = 0;
  // Hashes a file's contents under the label "file <path>". Throws InputError if unreadable.
  virtual void addFile(const std::string& path) = 0;
};

// What a node sees while it computes.
class ComputeContext {
 public:
  virtual ~ComputeContext() = default;
  virtual const std::string& nodeId() const = 0;
  virtual const Json& params() const = 0;
  virtual Value inputValue(const std::string& port) = 0;
  virtual void setOutput(const std::string& port, Value v) = 0;
  virtual Interrupter& interrupter() = 0;
  virtual NodeLog& log() = 0;
  virtual int threads() const = 0;  // the run's thread budget (for information; TBB enforces it)
  // Per-item cache inside one node (Gaffer's per-tile / per-location caching): returns the bytes
  // stored under `key` in the run's cache, or runs make(), stores its result and returns it. `key`
  // must hash everything the item's bytes depend on (params, input data, file contents); the engine
  // mixes in the node type and version. make() must be deterministic, so a cached and a computed
  // item are the same bytes. Thread-safe (may be called from TBB tasks inside compute). Without a
  // cache (or in tests through a bare ComputeContext) it just calls make().
  virtual std::vector<uint8_t> cachedItem(const Hash128& key, const std::function<std::vector<uint8_t>()>& make) {
    (void)key;
    return make();
  }

  double getFloat(const std::string& p) const { return params().at(p).get<double>(); }
  int64_t getInt(const std::string& p) const { return params().at(p).get<int64_t>(); }
  bool getBool(const std::string& p) const { return params().at(p).get<bool>(); }
  std::string getString(const std::string& p) const { return params().at(p).get<std::string>(); }

  template <class T>
  std::shared_ptr<const T> input(const std::string& port) {
    Value v = inputValue(port);
    if (!v) return nullptr;
    return v.as<T>();
  }
  template <class T>
  std::shared_ptr<const T> requireInput(const std::string& port) {
    auto p = input<T>(port);
    if (!p) throw InputError("input '" + port + "' is not connected");
    return p;
  }
  template <class T>
  void output(const std::string& port, std::shared_ptr<const T> v) {
    const ValueType* t = ValueTypeRegistry::instance().find(typeid(T));
    if (!t) throw ComputeError(std::string("output '") + port + "': value type not registered");
    setOutput(port, Value{t, std::move(v)});
  }
};

class NodeRegistry {
 public:
  static NodeRegistry& instance();
  // Throws std::invalid_argument on a duplicate name or an unknown port value type.
  void add(NodeType t);
  const NodeType* find(const std::string& name) const;
  std::vector<const NodeType*> all() const;  // sorted by name
  void setCurrentPlugin(std::string p) { currentPlugin_ = std::move(p); }

 private:
  std::map<std::string, std::unique_ptr<NodeType>> types_;
  std::string currentPlugin_;
};

// Registration helper for built-in node source files:
//   static const bool registered = lodgraph::registerNode(makeMyNodeType());
bool registerNode(NodeType t);

// Helpers to build param tables tersely.
ParamSpec floatParam(std::string name, Json def, double lo, double hi, std::string unit, std::string doc,
                     bool loExclusive = false);
ParamSpec intParam(std::string name, Json def, double lo, double hi, std::string unit, std::string doc);
ParamSpec boolParam(std::string name, bool def, std::string doc);
ParamSpec stringParam(std::string name, Json def, std::string doc);
ParamSpec enumParam(std::string name, std::string def, std::vector<std::string> values, std::string doc);
ParamSpec fileParam(std::string name, Json def, std::string doc);
ParamSpec pathParam(std::string name, Json def, std::string doc);

}  // namespace lodgraph
