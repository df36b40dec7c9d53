// The executor. Keys are computed separately from compute (Gaffer):
//   node key = H(node type, implementation version, canonical params,
//                content hash of each connected input value, external state (file contents, ...)).
// An action record maps a node key to the content hashes of its outputs; values are stored by
// content hash. Because consumers key on *content*, a node that recomputes but yields identical
// bytes on a port leaves that port's consumers cached (early cutoff).
#include "lodgraph/engine.hpp"

#include <chrono>
#include <filesystem>
#include <mutex>
#include <queue>
#include <set>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include "lodgraph/data/files.hpp"

namespace lodgraph {

namespace fs = std::filesystem;

int RunReport::computed() const {
  int n = 0;
  for (auto& r : nodes) n += r.status == "computed";
  return n;
}
int RunReport::cached() const {
  int n = 0;
  for (auto& r : nodes) n += r.status == "cached";
  return n;
}
const NodeRunRecord* RunReport::find(const std::string& id) const {
  for (auto& r : nodes)
    if (r.id == id) return &r;
  return nullptr;
}
Json RunReport::toJson() const {
  Json j;
  j["nodes"] = Json::array();
  for (auto& r : nodes) {
    Json n = {{"id", r.id},         {"type", r.type}, {"status", r.status},    {"seconds", r.seconds},
              {"reason", r.reason}, {"key", r.key},   {"warnings", r.warnings}};
    if (r.itemsCached || r.itemsComputed) n["items"] = {{"cached", r.itemsCached}, {"computed", r.itemsComputed}};
    j["nodes"].push_back(std::move(n));
  }
  j["written"] = written;
  j["unchanged"] = unchanged;
  j["warnings"] = warnings;
  j["computed"] = computed();
  j["cached"] = cached();
  return j;
}

struct Engine::Impl {
  const Graph& g;
  RunOptions opts;
  Cache cache;
  std::vector<std::vector<size_t>> consumers;
  std::atomic<bool> stop{false};
  std::mutex eventMutex;

  struct NodeState {
    std::mutex m;   // held while the node's key/value is resolved (lock order: downstream -> upstream)
    std::mutex wm;  // guards rec.warnings (logged from worker threads inside compute)
    bool keyed = false;
    Hash128 key;
    Json keyParts;                          // for "why recomputed"
    std::map<std::string, Hash128> outHash;  // content hash per output port
    std::map<std::string, Value> pinned;     // values kept when the cache is not persistent
    NodeRunRecord rec;
    bool done = false;
  };
  std::vector<std::unique_ptr<NodeState>> st;
  std::mutex actionMutex;
  std::map<std::string, Json> memActions;  // action records when not persistent
  std::mutex fileHashMutex;
  std::map<std::string, Hash128> fileHashes;  // per run: path -> content hash

  std::mutex errMutex;
  std::map<size_t, std::exception_ptr> errors;  // by topological index: report the first

  Impl(const Graph& graph, RunOptions o)
      : g(graph), opts(std::move(o)), cache(opts.cacheDir, opts.cacheDir.empty() ? SIZE_MAX : opts.memoryBudget) {
    cache.setFailWrites(opts.failCacheWrites);
    consumers = g.consumers();
    for (size_t i = 0; i < g.nodes.size(); ++i) {
      st.push_back(std::make_unique<NodeState>());
      st[i]->rec.id = g.nodes[i].id;
      st[i]->rec.type = g.nodes[i].type->name;
    }
  }

  void emit(RunEvent e) {
    if (!opts.onEvent) return;
    std::lock_guard<std::mutex> lock(eventMutex);
    opts.onEvent(e);
  }

  bool cancelled() const { return stop.load() || (opts.cancel && opts.cancel->load()); }

  Hash128 fileHash(const std::string& path) {
    {
      std::lock_guard<std::mutex> lock(fileHashMutex);
      auto it = fileHashes.find(path);
      if (it != fileHashes.end()) return it->second;
    }
    Hash128 h = hashFile(path);
    std::lock_guard<std::mutex> lock(fileHashMutex);
    fileHashes[path] = h;
    return h;
  }

  // ---- action records: node key -> output content hashes ----
  std::optional<Json> getAction(const Hash128& key) {
    if (!cache.persistent()) {
      std::lock_guard<std::mutex> lock(actionMutex);
      auto it = memActions.find(key.hex());
      if (it == memActions.end()) return std::nullopt;
      return it->second;
    }
    return cache.getRecord("action-" + key.hex());
  }
  void putAction(const Hash128& key, const Json& a) {
    if (!cache.persistent()) {
      std::lock_guard<std::mutex> lock(actionMutex);
      memActions[key.hex()] = a;
      return;
    }
    cache.putRecord("action-" + key.hex(), a);
  }
  std::string identity(size_t i) const {
    std::string file = g.file.empty() ? std::string("<memory>") : fs::absolute(g.file).lexically_normal().string();
    return "node-" + hashBytes(file + "\n" + g.nodes[i].id).hex();
  }

  // ---- contexts ----
  struct HashCtx : HashContext {
    Impl& e;
    size_t i;
    Json& parts;
    HashCtx(Impl& e_, size_t i_, Json& p) : e(e_), i(i_), parts(p) {}
    const Json& params() const override { return e.g.nodes[i].params; }
    Value inputValue(const std::string& port) override { return e.input(i, port); }
    void addExternal(const std::string& label, const Hash128& h) override { parts["external"][label] = h.hex(); }
    void addFile(const std::string& path) override { addExternal("file " + path, e.fileHash(path)); }
  };

  struct Log : NodeLog {
    Impl& e;
    size_t i;
    Log(Impl& e_, size_t i_) : e(e_), i(i_) {}
    void info(const std::string& msg) override { e.emit({RunEvent::Info, e.g.nodes[i].id, -1, msg}); }
    void warn(const std::string& msg) override {
      {
        std::lock_guard<std::mutex> lock(e.st[i]->wm);
        e.st[i]->rec.warnings.push_back(msg);
      }
      e.emit({RunEvent::Warning, e.g.nodes[i].id, -1, msg});
    }
  };

  struct ComputeCtx : ComputeContext {
    Impl& e;
    size_t i;
    std::map<std::string, Value> outputs;
    Interrupter intr;
    Log logger;
    ComputeCtx(Impl& e_, size_t i_)
        : e(e_), i(i_),
          intr(&e_.stop, [this](float f) { e.emit({RunEvent::Progress, e.g.nodes[i].id, f, {}}); }, e_.opts.cancel),
          logger(e_, i_) {}
    const std::string& nodeId() const override { return e.g.nodes[i].id; }
    const Json& params() const override { return e.g.nodes[i].params; }
    Value inputValue(const std::string& port) override { return e.input(i, port); }
    void setOutput(const std::string& port, Value v) override {
      const PortSpec* p = e.g.nodes[i].type->output(port);
      if (!p) throw ComputeError("node set unknown output '" + port + "'");
      if (!v || v.type->name != p->type)
        throw ComputeError("output '" + port + "' must be " + p->type + (v ? ", got " + v.type->name : ", got nothing"));
      outputs[port] = std::move(v);
    }
    Interrupter& interrupter() override { return intr; }
    NodeLog& log() override { return logger; }
    int threads() const override { return e.opts.threads; }
    std::vector<uint8_t> cachedItem(const Hash128& key,
                                    const std::function<std::vector<uint8_t>()>& make) override {
      const NodeType& t = *e.g.nodes[i].type;
      Hasher h;
      h.add(std::string_view("lodgraph-item-v1"));
      h.add(std::string_view(t.name));
      h.add(std::string_view(std::to_string(t.version)));
      h.add(std::string_view(key.hex()));
      Hash128 k = h.digest();
      std::string warning;
      if (auto bytes = e.cache.getItem(k, &warning)) {
        std::lock_guard<std::mutex> lock(e.st[i]->wm);
        e.st[i]->rec.itemsCached++;
        return std::vector<uint8_t>(bytes->begin(), bytes->end());
      }
      if (!warning.empty()) logger.warn(warning);
      std::vector<uint8_t> out = make();
      e.cache.putItem(k, std::string_view(reinterpret_cast<const char*>(out.data()), out.size()));
      std::lock_guard<std::mutex> lock(e.st[i]->wm);
      e.st[i]->rec.itemsComputed++;
      return out;
    }
  };

  // The value on node i's input port (empty if unconnected).
  Value input(size_t i, const std::string& port) {
    auto it = g.nodes[i].inputs.find(port);
    if (it == g.nodes[i].inputs.end()) return {};
    size_t up = g.index.at(it->second.node);
    return ensureValue(up, it->second.port);
  }

  // ---- keys ----
  void computeKey(size_t i) {
    auto& s = *st[i];
    if (s.keyed) return;
    const NodeInstance& n = g.nodes[i];
    Json parts;
    parts["type"] = n.type->name;
    parts["version"] = n.type->version;
    parts["params"] = Json::object();
    for (auto& [k, v] : n.params.items()) parts["params"][k] = v.dump();
    parts["inputs"] = Json::object();
    for (auto& [port, ref] : n.inputs) {
      auto& us = *st[g.index.at(ref.node)];
      parts["inputs"][port] = us.outHash.at(ref.port).hex();
    }
    parts["external"] = Json::object();
    for (auto& p : n.type->params)
      if (p.type == ParamType::File && n.params.contains(p.name) && !n.params[p.name].get<std::string>().empty()) {
        std::string path = n.params[p.name].get<std::string>();
        parts["external"]["file " + path] = fileHash(path).hex();
      }
    if (n.type->hashExtra) {
      HashCtx hc(*this, i, parts);
      // Isolated: while this thread waits inside the node it must not pick up unrelated tasks
      // that could need a mutex it holds.
      tbb::this_task_arena::isolate([&] { n.type->hashExtra(hc); });
    }
    Hasher h;
    h.add(std::string_view("lodgraph-node-key-v1"));
    h.add(std::string_view(parts.dump()));
    s.key = h.digest();
    s.keyParts = parts;
    s.keyed = true;
    s.rec.key = s.key.hex();
  }

  static std::string whyChanged(const Json& prev, const Json& cur) {
    std::vector<std::string> why;
    if (prev.value("type", "") != cur.value("type", "") || prev.value("version", -1) != cur.value("version", -1))
      why.push_back("node implementation version changed");
    for (const char* sect : {"params", "inputs", "external"}) {
      const char* what = std::string(sect) == "params" ? "param" : std::string(sect) == "inputs" ? "input" : "";
      Json p = prev.value(sect, Json::object()), c = cur.value(sect, Json::object());
      std::set<std::string> keys;
      for (auto& [k, v] : p.items()) keys.insert(k);
      for (auto& [k, v] : c.items()) keys.insert(k);
      for (auto& k : keys)
        if (p.value(k, Json()) != c.value(k, Json()))
          why.push_back(std::string(what) + (*what ? " " : "") + k + (p.contains(k) ? (c.contains(k) ? " changed" : " removed") : " added"));
    }
    if (why.empty()) return "cache entry missing";
    std::string r;
    for (size_t k = 0; k < why.size() && k < 4; ++k) r += (k ? ", " : "") + why[k];
    if (why.size() > 4) r += ", +" + std::to_string(why.size() - 4) + " more";
    return r;
  }

  // ---- compute (called with st[i]->m held) ----
  void computeNode(size_t i, const std::string& reasonOverride) {
    auto& s = *st[i];
    const NodeInstance& n = g.nodes[i];
    if (cancelled()) throw Cancelled();
    std::string reason = reasonOverride;
    if (reason.empty()) {
      auto prev = cache.getRecord(identity(i));
      reason = prev ? whyChanged(*prev, s.keyParts) : "no previous run";
    }
    emit({RunEvent::NodeStart, n.id, -1, reason});
    auto t0 = std::chrono::steady_clock::now();
    ComputeCtx ctx(*this, i);
    tbb::this_task_arena::isolate([&] { n.type->compute(ctx); });
    if (cancelled()) throw Cancelled();
    Json action;
    action["outputs"] = Json::object();
    for (auto& p : n.type->outputs) {
      auto it = ctx.outputs.find(p.name);
      if (it == ctx.outputs.end()) throw ComputeError("node did not produce its output '" + p.name + "'");
      ByteWriter w;
      it->second.type->serialize(it->second.data.get(), w);
      Hasher h;
      h.add(std::string_view(it->second.type->name));
      h.add(std::string_view(w.bytes()));
      Hash128 ch = h.digest();
      auto old = s.outHash.find(p.name);
      if (old != s.outHash.end() && !(old->second == ch))
        Log(*this, i).warn("output '" + p.name + "' differs from its cached value: the node is not deterministic");
      s.outHash[p.name] = ch;
      if (n.type->cachePolicy == CachePolicy::Memory) {
        s.pinned[p.name] = it->second;  // held for the run, never written to disk
      } else {
        cache.putSerialized(ch, it->second, w.bytes());
        if (!cache.persistent()) s.pinned[p.name] = it->second;
      }
      action["outputs"][p.name] = ch.hex();
    }
    // A file the key hashed may have changed while the node ran (a texture saved mid-run): its outputs may come
    // from the new contents, so they are not recorded under the key of the old ones (an undo would then be served
    // them); the next run recomputes.
    std::string changedFile;
    const Json external = s.keyParts.value("external", Json::object());
    for (auto& [label, hex] : external.items())
      if (label.rfind("file ", 0) == 0 && hex.is_string()) {
        const std::string path = label.substr(5);
        Hash128 now{};
        try {
          now = hashFile(path);
        } catch (const InputError&) {
        }
        if (now.hex() != hex.get<std::string>()) {
          changedFile = path;
          break;
        }
      }
    if (changedFile.empty()) {
      putAction(s.key, action);
    } else {
      Log(*this, i).warn("file " + changedFile + " changed while the node ran: its result is used but not cached");
    }
    s.rec.status = "computed";
    s.rec.reason = reason;
    s.rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Json record = s.keyParts;
    record["seconds"] = s.rec.seconds;  // a cost estimate for scheduling the next runs (not part of the key)
    cache.putRecord(identity(i), record);
  }

  Value ensureValue(size_t i, const std::string& port) {
    auto& s = *st[i];
    std::lock_guard<std::mutex> lock(s.m);
    auto pin = s.pinned.find(port);
    if (pin != s.pinned.end()) return pin->second;
    auto h = s.outHash.find(port);
    if (h == s.outHash.end()) throw ComputeError("internal: value of " + g.nodes[i].id + "." + port + " requested before it was resolved");
    std::string warning;
    if (auto v = cache.get(h->second, &warning)) return *v;
    if (!warning.empty()) {
      {
        std::lock_guard<std::mutex> wl(s.wm);
        s.rec.warnings.push_back(warning);
      }
      emit({RunEvent::Warning, g.nodes[i].id, -1, warning});
    }
    computeNode(i, !warning.empty()                                         ? "cache entry corrupt"
                   : g.nodes[i].type->cachePolicy == CachePolicy::Memory ? "not kept on disk (cache policy memory)"
                                                                          : "cache entry missing");
    auto pin2 = s.pinned.find(port);
    if (pin2 != s.pinned.end()) return pin2->second;
    if (auto v = cache.get(s.outHash.at(port), &warning)) return *v;
    throw ComputeError("value of " + g.nodes[i].id + "." + port + " could not be stored (memory budget too small?)");
  }

  // Resolves node i: key, then cached (action record + all payloads present) or computed.
  void process(size_t i) {
    auto& s = *st[i];
    std::lock_guard<std::mutex> lock(s.m);
    if (s.done) throw ComputeError("internal: node scheduled twice");
    auto t0 = std::chrono::steady_clock::now();
    computeKey(i);
    bool hit = false;
    if (auto a = getAction(s.key)) {
      try {
        std::map<std::string, Hash128> hashes;
        bool all = true;
        for (auto& p : g.nodes[i].type->outputs) {
          auto hx = (*a)["outputs"].at(p.name).get<std::string>();
          hashes[p.name] = Hash128::fromHex(hx);
          // A memory-policy output is never on disk: the action alone makes the hit (recomputed if needed).
          if (g.nodes[i].type->cachePolicy != CachePolicy::Memory && !cache.contains(hashes[p.name])) all = false;
        }
        if (all) {
          s.outHash = hashes;
          hit = true;
        }
      } catch (...) {
        hit = false;  // a foreign or torn action record: recompute
      }
    }
    if (hit) {
      s.rec.status = "cached";
      s.rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!cache.persistent())
        for (auto& [p, h] : s.outHash)
          if (auto v = cache.get(h)) s.pinned[p] = *v;
      // The "why recomputed" record is only written when a node computes: a hit costs no writes.
    } else {
      computeNode(i, "");
    }
    s.done = true;
    emit({RunEvent::NodeFinish, g.nodes[i].id, -1, {}, &s.rec});
  }

  void fail(size_t i, std::exception_ptr e) {
    {
      std::lock_guard<std::mutex> lock(errMutex);
      errors.emplace(i, e);
    }
    stop = true;
  }

  [[noreturn]] void rethrowLocated(size_t i, std::exception_ptr ep) {
    const NodeInstance& n = g.nodes[i];
    std::string where = n.where();
    try {
      std::rethrow_exception(ep);
    } catch (const Cancelled&) {
      throw;
    } catch (const Error& e) {
      std::string w = where;
      if (!e.where().empty()) {
        // A params/ location is relative to the node's JSON pointer; file locations are appended.
        if (e.where().rfind("params/", 0) == 0) w = n.pointer + "/" + e.where() + (n.instance.empty() ? "" : " (" + n.id + ")");
        else w = where + ": " + e.where();
      }
      throw Error(e.exitCode(), w, e.what());
    } catch (const std::bad_alloc&) {
      throw Error(kExitCompute, where, "out of memory");
    } catch (const std::exception& e) {
      throw Error(kExitCompute, where, e.what());
    }
  }

  RunReport run() {
    std::unique_ptr<tbb::global_control> gc;
    if (opts.threads > 0)
      gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(opts.threads));
    size_t N = g.nodes.size();
    std::vector<std::atomic<int>> pending(N);
    for (size_t i = 0; i < N; ++i) {
      std::set<std::string> ups;
      for (auto& [p, ref] : g.nodes[i].inputs) ups.insert(ref.node);
      pending[i] = int(ups.size());
    }
    // Critical-path-first scheduling: every ready node goes into one queue and each task runs the ready
    // node with the costliest path below it (ties: the lower index). A node's cost is its compute seconds
    // of the last run that computed it (kept in its "why" record; 1 s when unknown). Only the order in
    // which ready nodes start changes (values never depend on it); e.g. after a texture edit the per-level
    // replay -> filter chain and the manifest fold go before exports that nothing waits for.
    std::vector<double> depth(N, 1.0);  // cost of the costliest path from i to a sink, i included
    if (cache.persistent())
      for (size_t i = 0; i < N; ++i)
        if (auto r = cache.getRecord(identity(i)); r && r->contains("seconds") && (*r)["seconds"].is_number())
          depth[i] = std::clamp((*r)["seconds"].get<double>(), 1e-3, 1e6);
    {
      const std::vector<double> cost = depth;
      std::vector<size_t> left(N), order;
      order.reserve(N);
      for (size_t i = 0; i < N; ++i)
        if ((left[i] = consumers[i].size()) == 0) order.push_back(i);
      std::vector<std::vector<size_t>> ups(N);
      for (size_t i = 0; i < N; ++i)
        for (size_t c : consumers[i]) ups[c].push_back(i);
      for (size_t k = 0; k < order.size(); ++k)
        for (size_t u : ups[order[k]]) {
          depth[u] = std::max(depth[u], cost[u] + depth[order[k]]);
          if (--left[u] == 0) order.push_back(u);
        }
    }
    auto later = [&](size_t a, size_t b) { return depth[a] != depth[b] ? depth[a] < depth[b] : a > b; };
    std::priority_queue<size_t, std::vector<size_t>, decltype(later)> ready(later);
    std::mutex readyMutex;
    tbb::task_group tg;
    std::function<void(size_t)> launch = [&](size_t n) {
      {
        std::lock_guard<std::mutex> lock(readyMutex);
        ready.push(n);
      }
      // One task per pushed node; each runs the best node ready when it starts (never an empty queue:
      // its own push came first, and every task pops exactly one).
      tg.run([&] {
        size_t i;
        {
          std::lock_guard<std::mutex> lock(readyMutex);
          i = ready.top();
          ready.pop();
        }
        if (cancelled()) return;
        try {
          process(i);
        } catch (...) {
          fail(i, std::current_exception());
          return;
        }
        for (size_t c : consumers[i])
          if (--pending[c] == 0) launch(c);
      });
    };
    // Collect the roots before launching any: running tasks decrement `pending`, and a node whose
    // count they bring to zero is launched by them (scanning while launching would launch it twice).
    std::vector<size_t> roots;
    for (size_t i = 0; i < N; ++i)
      if (pending[i] == 0) roots.push_back(i);
    for (size_t i : roots) launch(i);
    tg.wait();
    if (!errors.empty()) {
      // Prefer a real failure over the cancellations it caused.
      for (auto& [i, e] : errors) {
        try {
          std::rethrow_exception(e);
        } catch (const Cancelled&) {
          continue;
        } catch (...) {
        }
        rethrowLocated(i, e);
      }
      throw Cancelled();
    }
    if (opts.cancel && opts.cancel->load()) throw Cancelled();

    RunReport rep;
    if (opts.writeOutputs) {
      // Materialize output files only after the whole graph succeeded: nothing half-written.
      std::vector<std::pair<size_t, std::shared_ptr<const FileSet>>> sets;
      for (size_t i = 0; i < N; ++i)
        for (auto& p : g.nodes[i].type->outputs)
          if (p.type == ValueTypeName<FileSet>::value) sets.push_back({i, ensureValue(i, p.name).as<FileSet>()});
      for (auto& [i, fsv] : sets)
        for (auto& f : fsv->files) {
          if (cancelled()) throw Cancelled();
          try {
            bool wrote = writeFileAtomic(f.path, f.bytes);
            (wrote ? rep.written : rep.unchanged).push_back(f.path);
            emit({RunEvent::FileWritten, g.nodes[i].id, -1, (wrote ? "wrote " : "unchanged ") + f.path});
          } catch (const Error& e) {
            throw OutputError(e.what(), g.nodes[i].where() + ": " + e.where());
          }
        }
    }
    // Built last: loading outputs may have recomputed nodes whose cache entries were corrupt.
    for (auto& s : st) rep.nodes.push_back(s->rec);
    for (auto& r : rep.nodes)
      for (auto& w : r.warnings) rep.warnings.push_back(r.id + ": " + w);
    return rep;
  }
};

Engine::Engine(const Graph& g, RunOptions opts) : impl_(std::make_unique<Impl>(g, std::move(opts))) {}
Engine::~Engine() = default;
RunReport Engine::run() { return impl_->run(); }

Value Engine::output(const std::string& nodeId, const std::string& port) {
  auto it = impl_->g.index.find(nodeId);
  if (it == impl_->g.index.end()) throw std::invalid_argument("no node '" + nodeId + "'");
  return impl_->ensureValue(it->second, port);
}

Hash128 Engine::key(const std::string& nodeId) const {
  auto it = impl_->g.index.find(nodeId);
  if (it == impl_->g.index.end()) throw std::invalid_argument("no node '" + nodeId + "'");
  return impl_->st[it->second]->key;
}

RunReport runGraphFile(const std::string& path, const std::map<std::string, std::string>& overrides, const RunOptions& opts) {
  Graph g = loadGraph(path, overrides);
  Engine e(g, opts);
  return e.run();
}

}  // namespace lodgraph
