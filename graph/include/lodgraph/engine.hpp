// Executes a validated graph: keys (hash) separate from compute, TBB task parallelism over
// independent nodes, the cache, the run log, and atomic materialization of output files.
#pragma once
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "lodgraph/cache.hpp"
#include "lodgraph/graph.hpp"

namespace lodgraph {

struct NodeRunRecord {
  std::string id;
  std::string type;
  std::string status;  // "computed" | "cached"
  double seconds = 0;  // compute (or load) time
  std::string reason;  // why it recomputed: "param resolution changed", "input mesh changed", ...
  std::string key;     // hex cache key of the node
  std::vector<std::string> warnings;
  int itemsCached = 0;    // per-item cache (ComputeContext::cachedItem): items loaded
  int itemsComputed = 0;  // ... and items computed
};

struct RunEvent {
  enum Kind { NodeStart, NodeFinish, Progress, Warning, Info, FileWritten } kind;
  std::string node;
  float progress = -1;
  std::string message;
  const NodeRunRecord* record = nullptr;
};

struct RunOptions {
  std::string cacheDir;  // empty: memory only (--no-cache)
  size_t memoryBudget = size_t(2) << 30;
  int threads = 0;       // 0: all cores
  bool writeOutputs = true;
  const std::atomic<bool>* cancel = nullptr;
  std::function<void(const RunEvent&)> onEvent;  // called from worker threads (serialized)
  bool failCacheWrites = false;                  // test hook
};

struct RunReport {
  std::vector<NodeRunRecord> nodes;  // in graph (topological) order
  std::vector<std::string> written;    // files written
  std::vector<std::string> unchanged;  // files whose bytes already matched
  std::vector<std::string> warnings;
  int computed() const;
  int cached() const;
  const NodeRunRecord* find(const std::string& id) const;
  Json toJson() const;
};

class Engine {
 public:
  Engine(const Graph& g, RunOptions opts);
  ~Engine();
  // Runs the whole graph. Throws lodgraph::Error (located at the failing node) on failure.
  RunReport run();
  // After run(): the value on a node's output port (loaded from the cache if needed).
  Value output(const std::string& nodeId, const std::string& port);
  Hash128 key(const std::string& nodeId) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Convenience: validate + run with default options.
RunReport runGraphFile(const std::string& path, const std::map<std::string, std::string>& overrides,
                       const RunOptions& opts);

}  // namespace lodgraph
