// Graph engine: validation errors with JSON pointers, repeat blocks, the cache (hits, exact
// invalidation, early cutoff, touch-only, corrupt entries), materialized outputs.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

struct PluginEnv : ::testing::Environment {
  void SetUp() override { loadPlugin(std::string(LODGRAPH_TEST_PLUGIN_DIR) + "/testnodes.so"); }
};
const auto* kEnv = ::testing::AddGlobalTestEnvironment(new PluginEnv);

using lodgraph::test::slurp;
using lodgraph::test::spit;

// Parses `text` and returns the diagnostics (empty if valid).
std::vector<Diagnostic> diagnose(const std::string& text, const std::map<std::string, std::string>& sets = {}) {
  try {
    parseGraph(text, "g.json", sets);
  } catch (const ValidationError& e) {
    EXPECT_EQ(e.exitCode(), kExitInvalid);
    return e.diagnostics();
  }
  return {};
}

::testing::AssertionResult hasDiag(const std::vector<Diagnostic>& d, const std::string& pointer, const std::string& needle) {
  for (auto& x : d)
    if (x.pointer == pointer && x.message.find(needle) != std::string::npos) return ::testing::AssertionSuccess();
  std::string all;
  for (auto& x : d) all += "\n  " + x.str();
  return ::testing::AssertionFailure() << "no diagnostic at " << pointer << " containing '" << needle << "'; got:" << all;
}

const char* kChain = R"({
  "version": 1,
  "vars": {"x": 2, "out": "OUT"},
  "nodes": {
    "a": {"type": "TestNumber", "params": {"value": "${x}"}},
    "b": {"type": "TestNumber", "params": {"value": 10}},
    "sum": {"type": "TestAdd", "inputs": {"a": "a.out", "b": "b.out"}},
    "scaled": {"type": "TestAdd", "params": {"scale": 3}, "inputs": {"a": "sum.out"}},
    "other": {"type": "TestAdd", "inputs": {"a": "b.out"}},
    "write": {"type": "TestWrite", "params": {"path": "${out}/result.txt"}, "inputs": {"a": "scaled.out"}}
  }
})";

struct GraphRun {
  RunReport rep;
  std::set<std::string> computed() const {
    std::set<std::string> s;
    for (auto& n : rep.nodes)
      if (n.status == "computed") s.insert(n.id);
    return s;
  }
};

GraphRun runText(const std::string& text, const std::string& cacheDir, std::map<std::string, std::string> sets = {}) {
  Graph g = parseGraph(text, "", sets);
  RunOptions o;
  o.cacheDir = cacheDir;
  Engine e(g, o);
  return {e.run()};
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Validation: every error kind names its JSON pointer, and nothing runs.

TEST(Validation, MalformedJsonReportsLineAndColumn) {
  auto d = diagnose("{\n  \"version\": 1,\n  \"nodes\": {,}\n}");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NE(d[0].message.find("malformed JSON at g.json:3:"), std::string::npos) << d[0].message;
}

TEST(Validation, UnsupportedVersion) {
  EXPECT_TRUE(hasDiag(diagnose(R"({"version": 7, "nodes": {}})"), "/version", "unsupported format version 7"));
  EXPECT_TRUE(hasDiag(diagnose(R"({"nodes": {}})"), "/version", "missing format version"));
}

TEST(Validation, UnknownNodeType) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumbr"}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/type", "unknown node type 'TestNumbr'"));
  EXPECT_TRUE(hasDiag(d, "/nodes/n/type", "did you mean 'TestNumber'"));
}

TEST(Validation, UnknownParamWithSuggestion) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"valeu": 3}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/valeu", "unknown param 'valeu'"));
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/valeu", "did you mean 'value'"));
}

TEST(Validation, MissingRequiredParam) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestReadFile"}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params", "missing required param 'path'"));
}

TEST(Validation, WrongParamType) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"value": "big"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/value", "expected a float"));
  d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"delay_ms": 1.5}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/delay_ms", "expected an int"));
}

TEST(Validation, OutOfRange) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"delay_ms": -5}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/delay_ms", "out of range"));
  d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"value": 1e30}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/value", "out of range"));
}

TEST(Validation, UnknownInputPortAndOutputPort) {
  auto d = diagnose(R"({"version": 1, "nodes": {
    "a": {"type": "TestNumber"},
    "s": {"type": "TestAdd", "inputs": {"a": "a.out", "c": "a.out"}},
    "t": {"type": "TestAdd", "inputs": {"a": "a.result"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/s/inputs/c", "unknown input port 'c'"));
  EXPECT_TRUE(hasDiag(d, "/nodes/t/inputs/a", "has no output port 'result'"));
}

TEST(Validation, UnknownUpstreamNode) {
  auto d = diagnose(R"({"version": 1, "nodes": {"s": {"type": "TestAdd", "inputs": {"a": "nope.out"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/s/inputs/a", "unknown node 'nope'"));
}

TEST(Validation, MissingRequiredInput) {
  auto d = diagnose(R"({"version": 1, "nodes": {"s": {"type": "TestAdd"}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/s/inputs", "missing required input 'a'"));
}

TEST(Validation, PortTypeMismatch) {
  auto d = diagnose(R"({"version": 1, "nodes": {
    "g": {"type": "TestGrid"},
    "s": {"type": "TestAdd", "inputs": {"a": "g.mesh"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/s/inputs/a", "type mismatch: input 'a' of TestAdd expects Table, but 'g.mesh' is Mesh"));
}

TEST(Validation, UnresolvedVariable) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestNumber", "params": {"value": "${missing * 2}"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/value", "unresolved variable '${missing}'"));
}

TEST(Validation, CycleIsPrinted) {
  auto d = diagnose(R"({"version": 1, "nodes": {
    "a": {"type": "TestAdd", "inputs": {"a": "c.out"}},
    "b": {"type": "TestAdd", "inputs": {"a": "a.out"}},
    "c": {"type": "TestAdd", "inputs": {"a": "b.out"}},
    "d": {"type": "TestNumber"}}})");
  ASSERT_EQ(d.size(), 1u);
  // The cycle in data-flow order, closed.
  EXPECT_NE(d[0].message.find("cycle: "), std::string::npos);
  for (const char* s : {"a -> b", "b -> c", "c -> a"}) EXPECT_NE(d[0].message.find(s), std::string::npos) << d[0].message;
}

TEST(Validation, MissingInputFileAndUnknownSetVariable) {
  auto d = diagnose(R"({"version": 1, "nodes": {"n": {"type": "TestReadFile", "params": {"path": "/no/such/file.obj"}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/n/params/path", "file not found: /no/such/file.obj"));
  d = diagnose(R"({"version": 1, "vars": {"levels": 3}, "nodes": {}})", {{"levles", "4"}});
  EXPECT_TRUE(hasDiag(d, "/vars", "no variable 'levles'"));
  EXPECT_TRUE(hasDiag(d, "/vars", "did you mean 'levels'"));
}

TEST(Validation, CollectsEveryProblem) {
  auto d = diagnose(R"({"version": 1, "nodes": {
    "a": {"type": "TestNumber", "params": {"value": "x", "bogus": 1}},
    "b": {"type": "Nope"}}})");
  EXPECT_GE(d.size(), 3u);
}

TEST(Validation, UnknownKeysAreTypos) {
  auto d = diagnose(R"({"version": 1, "node": {}})");
  EXPECT_TRUE(hasDiag(d, "/node", "did you mean 'nodes'"));
  d = diagnose(R"({"version": 1, "nodes": {"a": {"type": "TestNumber", "param": {}}}})");
  EXPECT_TRUE(hasDiag(d, "/nodes/a/param", "did you mean 'params'"));
}

// ---------------------------------------------------------------------------------------------
// Variables, expressions and repeat blocks.

TEST(Expressions, TypedAndInterpolated) {
  VarMap v{{"r0", 0.5}, {"k", 3}, {"name", "lod"}};
  EXPECT_DOUBLE_EQ(substitute("${r0 * 2^k}", v).get<double>(), 4.0);
  EXPECT_EQ(substitute("${name}${k}.ply", v).get<std::string>(), "lod3.ply");
  EXPECT_EQ(substitute("${k == 0 ? 'first' : 'next'}", v).get<std::string>(), "next");
  EXPECT_EQ(substitute("${max(1, k - 5)}", v).get<int64_t>(), 1);
  EXPECT_THROW(substitute("${k +}", v), ExprError);
  EXPECT_THROW(substitute("${nope}", v), ExprError);
}

TEST(Repeat, ExpandsAChainWithCarry) {
  const char* text = R"({
    "version": 1,
    "vars": {"levels": 4, "r0": 0.25},
    "nodes": {"seed": {"type": "TestNumber", "params": {"value": 1}}},
    "repeat": {
      "lod": {
        "count": "${levels}", "index": "k",
        "vars": {"r": "${r0 * 2^k}"},
        "carry": {"prev": {"init": "seed.out", "next": "step.out"}},
        "nodes": {
          "step": {"type": "TestAdd", "params": {"scale": "${r}"}, "inputs": {"a": "${prev}"}},
          "side": {"type": "TestAdd", "inputs": {"a": "step.out", "b": "seed.out"}}
        }
      }
    }
  })";
  Graph g = parseGraph(text, "");
  ASSERT_EQ(g.nodes.size(), 1u + 4 * 2);
  EXPECT_EQ(g.find("lod0/step")->inputs.at("a").node, "seed");
  EXPECT_EQ(g.find("lod3/step")->inputs.at("a").node, "lod2/step");
  EXPECT_EQ(g.find("lod2/side")->inputs.at("a").node, "lod2/step");  // local name -> same instance
  EXPECT_EQ(g.find("lod2/side")->inputs.at("b").node, "seed");       // global name
  EXPECT_DOUBLE_EQ(g.find("lod3/step")->params["scale"].get<double>(), 2.0);
  TempDir t;
  Engine e(g, RunOptions{});
  e.run();
  // value = 1 * 0.25 * 0.5 * 1 * 2
  EXPECT_DOUBLE_EQ(e.output("lod3/step", "out").as<Table>()->data["value"].get<double>(), 0.25);
}

TEST(Repeat, ErrorsNameTheBlockPointerAndInstance) {
  auto d = diagnose(R"({"version": 1, "vars": {"n": 3},
    "repeat": {"lod": {"count": "${n}", "index": "k", "nodes": {
       "x": {"type": "TestNumber", "params": {"value": "${k == 2 ? 'bad' : 1}"}}}}}})");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].pointer, "/repeat/lod/nodes/x/params/value");
  EXPECT_NE(d[0].message.find("(in lod2/x)"), std::string::npos) << d[0].message;
}

// A non-string repeat index (found by fuzz_graph: a JSON type_error escaped the parser) is a located diagnostic.
TEST(Repeat, NonStringIndexIsALocatedError) {
  for (const char* index : {R"({"r": "${k}"})", "3", "null", "[\"k\"]"}) {
    auto d = diagnose(std::string(R"({"version": 1, "repeat": {"lod": {"count": 2, "index": )") + index +
                      R"(, "nodes": {"x": {"type": "TestNumber", "params": {"value": 1}}}}}})");
    ASSERT_EQ(d.size(), 1u) << index;
    EXPECT_EQ(d[0].pointer, "/repeat/lod/index") << index;
  }
}

// ---------------------------------------------------------------------------------------------
// Cache behaviour.

TEST(Cache, RerunComputesNothingAndWritesIdenticalBytes) {
  TempDir t;
  std::string text = std::string(kChain);
  auto sets = std::map<std::string, std::string>{{"out", t / "out"}};
  GraphRun r1 = runText(text, t / "cache", sets);
  EXPECT_EQ(r1.rep.computed(), 6);
  std::string bytes = slurp(t / "out/result.txt");
  EXPECT_EQ(bytes, "{\"value\":36.0}\n");
  auto mtime = fs::last_write_time(t / "out/result.txt");
  GraphRun r2 = runText(text, t / "cache", sets);
  EXPECT_EQ(r2.rep.computed(), 0);
  EXPECT_EQ(r2.rep.cached(), 6);
  EXPECT_EQ(slurp(t / "out/result.txt"), bytes);
  EXPECT_EQ(fs::last_write_time(t / "out/result.txt"), mtime);  // identical bytes: not rewritten
  EXPECT_EQ(r2.rep.unchanged.size(), 1u);
}

TEST(Cache, ParamChangeRecomputesExactlyThatNodeAndDependents) {
  TempDir t;
  auto sets = std::map<std::string, std::string>{{"out", t / "out"}};
  runText(kChain, t / "cache", sets);
  sets["x"] = "5";
  GraphRun r = runText(kChain, t / "cache", sets);
  EXPECT_EQ(r.computed(), (std::set<std::string>{"a", "sum", "scaled", "write"}));
  EXPECT_EQ(r.rep.find("a")->reason, "param value changed");
  EXPECT_EQ(r.rep.find("sum")->reason, "input a changed");
  EXPECT_EQ(slurp(t / "out/result.txt"), "{\"value\":45.0}\n");
}

TEST(Cache, UpstreamChangeOnlyInvalidatesDownstream) {
  TempDir t;
  std::string text = kChain;
  auto sets = std::map<std::string, std::string>{{"out", t / "out"}};
  runText(text, t / "cache", sets);
  std::string changed = text;
  changed.replace(changed.find("\"value\": 10"), 11, "\"value\": 11");
  GraphRun r = runText(changed, t / "cache", sets);
  EXPECT_EQ(r.computed(), (std::set<std::string>{"b", "sum", "scaled", "other", "write"}));
}

TEST(Cache, EarlyCutoffWhenAnUpstreamRecomputesToTheSameBytes) {
  TempDir t;
  const char* text = R"({"version": 1, "vars": {"x": 2}, "nodes": {
    "a": {"type": "TestNumber", "params": {"value": "${x}"}},
    "sign": {"type": "TestSign", "inputs": {"a": "a.out"}},
    "after": {"type": "TestAdd", "params": {"scale": 7}, "inputs": {"a": "sign.out"}}}})";
  runText(text, t / "cache", {{"x", "2"}});
  GraphRun r = runText(text, t / "cache", {{"x", "3"}});  // sign(3) == sign(2)
  EXPECT_EQ(r.computed(), (std::set<std::string>{"a", "sign"}));
  EXPECT_EQ(r.rep.find("after")->status, "cached");
}

TEST(Cache, TouchWithoutContentChangeRecomputesNothing_EditRecomputes) {
  TempDir t;
  spit(t / "data.txt", "hello");
  std::string text = R"({"version": 1, "vars": {"p": ""}, "nodes": {
    "r": {"type": "TestReadFile", "params": {"path": "${p}"}},
    "s": {"type": "TestAdd", "inputs": {"a": "r.out"}}}})";
  auto sets = std::map<std::string, std::string>{{"p", t / "data.txt"}};
  runText(text, t / "cache", sets);
  fs::last_write_time(t / "data.txt", fs::file_time_type::clock::now() + std::chrono::hours(1));
  EXPECT_EQ(runText(text, t / "cache", sets).rep.computed(), 0);
  spit(t / "data.txt", "hello world");
  GraphRun r = runText(text, t / "cache", sets);
  EXPECT_EQ(r.computed(), (std::set<std::string>{"r", "s"}));
  EXPECT_EQ(r.rep.find("r")->reason, "file " + (t / "data.txt") + " changed");
}

// A file edited while the node that hashed it runs (the node reads the new contents under the key of the old
// ones): the result is used, with a warning, but not cached, so restoring the old contents (an undo) recomputes
// instead of serving the edited result.
TEST(Cache, FileEditedDuringComputeIsNotCachedUnderTheOldKey) {
  TempDir t;
  spit(t / "data.txt", "hello");
  std::string text = R"({"version": 1, "vars": {"p": "", "out": ""}, "nodes": {
    "r": {"type": "TestReadFile", "params": {"path": "${p}"}},
    "w": {"type": "TestWrite", "params": {"path": "${out}/len.txt"}, "inputs": {"a": "r.out"}}}})";
  auto sets = std::map<std::string, std::string>{{"p", t / "data.txt"}, {"out", t / "out"}};
  setenv("LODGRAPH_TEST_EDIT_DURING_COMPUTE", "hello world", 1);
  GraphRun edited = runText(text, t / "cache", sets);
  unsetenv("LODGRAPH_TEST_EDIT_DURING_COMPUTE");
  EXPECT_NE(slurp(t / "out/len.txt").find("11"), std::string::npos) << slurp(t / "out/len.txt");  // the new contents
  bool warned = false;
  for (auto& w : edited.rep.find("r")->warnings) warned |= w.find("changed while the node ran") != std::string::npos;
  EXPECT_TRUE(warned);
  spit(t / "data.txt", "hello");  // undo
  GraphRun undone = runText(text, t / "cache", sets);
  EXPECT_TRUE(undone.computed().count("r"));
  EXPECT_NE(slurp(t / "out/len.txt").find("5"), std::string::npos) << slurp(t / "out/len.txt");  // not the edited 11
  // Without an edit the same run is cached as usual.
  EXPECT_EQ(runText(text, t / "cache", sets).computed(), std::set<std::string>{});
}

TEST(Cache, CorruptOrTruncatedEntriesAreRecomputedWithAWarning) {
  TempDir t;
  auto sets = std::map<std::string, std::string>{{"out", t / "out"}};
  runText(kChain, t / "cache", sets);
  std::string expected = slurp(t / "out/result.txt");
  fs::remove(t / "out/result.txt");
  int n = 0;
  for (auto& e : fs::recursive_directory_iterator(t / "cache/objects")) {
    if (!e.is_regular_file()) continue;
    std::string b = slurp(e.path().string());
    if (n++ % 2 == 0) fs::resize_file(e.path(), b.size() / 2);  // truncated
    else {                                                    // flipped payload byte
      b[b.size() - 1] ^= 0x5a;
      spit(e.path().string(), b);
    }
  }
  ASSERT_GT(n, 0);
  GraphRun r = runText(kChain, t / "cache", sets);
  EXPECT_FALSE(r.rep.warnings.empty());
  bool sawCorrupt = false;
  for (auto& w : r.rep.warnings) sawCorrupt |= w.find("corrupt cache entry") != std::string::npos;
  EXPECT_TRUE(sawCorrupt);
  EXPECT_EQ(slurp(t / "out/result.txt"), expected);
  // And the cache is healthy again.
  EXPECT_EQ(runText(kChain, t / "cache", sets).rep.computed(), 0);
}

TEST(Cache, MemoryOnlyRunWorks) {
  TempDir t;
  GraphRun r = runText(kChain, "", {{"out", t / "out"}});
  EXPECT_EQ(r.rep.computed(), 6);
  EXPECT_EQ(slurp(t / "out/result.txt"), "{\"value\":36.0}\n");
}

TEST(Cache, EntryEncodingDetectsEveryTruncation) {
  auto tab = std::make_shared<Table>();
  tab->data = {{"a", 1}, {"b", {1, 2, 3}}};
  Value v{ValueTypeRegistry::instance().find("Table"), tab};
  std::string e = Cache::encodeEntry(v);
  EXPECT_EQ(Cache::decodeEntry(e).as<Table>()->data, tab->data);
  for (size_t n = 0; n < e.size(); ++n) EXPECT_ANY_THROW(Cache::decodeEntry(std::string_view(e).substr(0, n))) << n;
}

// Cache policy memory (NodeType::cachePolicy): the node's outputs are never written to the disk cache (every other
// entry is the same as with the disk policy: content hashes, so downstream keys do not change); an unchanged re-run
// reports it cached without computing it; a re-run whose downstream changes recomputes it on demand.
TEST(Cache, MemoryPolicyOutputsAreNeverOnDiskAndRecomputedWhenNeeded) {
  TempDir t;
  std::string mem = kChain;
  const std::string from = R"("scaled": {"type": "TestAdd")";
  mem.replace(mem.find(from), from.size(), R"("scaled": {"type": "TestAddMemory")");
  auto objects = [](const std::string& dir) {
    std::set<std::string> s;
    for (auto& x : fs::recursive_directory_iterator(fs::path(dir) / "objects"))
      if (x.is_regular_file()) s.insert(x.path().filename().string());
    return s;
  };
  GraphRun d = runText(kChain, t / "disk", {{"out", t / "out"}});
  GraphRun m1 = runText(mem, t / "mem", {{"out", t / "out"}});
  EXPECT_EQ(m1.rep.computed(), 6);
  EXPECT_EQ(slurp(t / "out/result.txt"), "{\"value\":36.0}\n");
  const auto od = objects(t / "disk"), om = objects(t / "mem");
  EXPECT_EQ(od.size(), om.size() + 1);  // exactly the memory node's output is missing
  EXPECT_TRUE(std::includes(od.begin(), od.end(), om.begin(), om.end()));
  EXPECT_EQ(d.rep.find("write")->key, m1.rep.find("write")->key);  // downstream keys: the same content hash

  GraphRun m2 = runText(mem, t / "mem", {{"out", t / "out"}});
  EXPECT_EQ(m2.rep.computed(), 0);
  EXPECT_EQ(m2.rep.find("scaled")->status, "cached");
  EXPECT_EQ(objects(t / "mem"), om);

  GraphRun m3 = runText(mem, t / "mem", {{"out", t / "out2"}});  // the writer changes: it needs scaled's value
  EXPECT_EQ(m3.computed(), (std::set<std::string>{"scaled", "write"}));
  EXPECT_EQ(m3.rep.find("scaled")->reason, "not kept on disk (cache policy memory)");
  EXPECT_EQ(slurp(t / "out2/result.txt"), "{\"value\":36.0}\n");
  EXPECT_TRUE(m3.rep.find("scaled")->warnings.empty());  // recomputed: the same output hash as recorded
  EXPECT_EQ(objects(t / "mem").size(), om.size() + 1);    // + the new writer's output, still not scaled's
}

// An entry is written as header + payload in two parts (no copy into one buffer): the file holds exactly
// encodeEntry's bytes, for values and for items, and reads back.
TEST(Cache, WrittenEntriesAreExactlyEncodeEntry) {
  TempDir t;
  Cache c(t / "cache");
  auto tab = std::make_shared<Table>();
  tab->data = {{"a", 1}, {"b", {1, 2, 3}}, {"c", std::string(100000, 'x')}};
  Value v{ValueTypeRegistry::instance().find("Table"), tab};
  ByteWriter w;
  v.type->serialize(v.data.get(), w);
  const Hash128 key = hashBytes("entry"), ikey = hashBytes("item");
  c.putSerialized(key, v, w.bytes());
  EXPECT_EQ(slurp(c.entryPath(key)), Cache::encodeEntry(v));
  EXPECT_EQ(slurp(c.entryPath(key)), Cache::encodeEntry("Table", w.bytes()));
  c.putItem(ikey, w.bytes());
  EXPECT_EQ(slurp(c.itemPath(ikey)), Cache::encodeEntry("item", w.bytes()));
  Cache fresh(t / "cache");  // no memory tier: read from disk
  auto back = fresh.get(key);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->as<Table>()->data, tab->data);
  EXPECT_EQ(fresh.getItem(ikey), std::optional<std::string>(w.bytes()));
}

TEST(Cache, WriteFailureIsAnOutputErrorAndLeavesNoEntry) {
  TempDir t;
  Graph g = parseGraph(kChain, "", {{"out", t / "out"}});
  RunOptions o;
  o.cacheDir = t / "cache";
  o.failCacheWrites = true;
  Engine e(g, o);
  try {
    e.run();
    FAIL() << "expected an OutputError";
  } catch (const Error& err) {
    EXPECT_EQ(err.exitCode(), kExitOutput);
  }
  size_t files = 0;
  for (auto& x : fs::recursive_directory_iterator(t / "cache")) files += x.is_regular_file();
  EXPECT_EQ(files, 0u);
  EXPECT_FALSE(fs::exists(t / "out/result.txt"));
}

// ---------------------------------------------------------------------------------------------
// Failures are located and write nothing.

TEST(Engine, ComputeErrorIsLocatedAndNothingIsWritten) {
  TempDir t;
  std::string text = R"({"version": 1, "nodes": {
    "a": {"type": "TestNumber"},
    "bad": {"type": "TestAdd", "params": {"fail": true}, "inputs": {"a": "a.out"}},
    "w": {"type": "TestWrite", "params": {"path": "OUT"}, "inputs": {"a": "a.out"}},
    "w2": {"type": "TestWrite", "params": {"path": "OUT2"}, "inputs": {"a": "bad.out"}}}})";
  std::string out = t / "o.txt";
  text.replace(text.find("OUT"), 3, out);
  Graph g = parseGraph(text, "");
  Engine e(g, RunOptions{});
  try {
    e.run();
    FAIL();
  } catch (const Error& err) {
    EXPECT_EQ(err.exitCode(), kExitInvalid);  // an InputError from the node
    EXPECT_EQ(err.where(), "/nodes/bad: input.txt:3");
    EXPECT_STREQ(err.what(), "deliberate failure");
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(Engine, MeshValuesRoundTripThroughTheDiskCache) {
  TempDir t;
  const char* text = R"({"version": 1, "nodes": {
    "g": {"type": "TestGrid", "params": {"n": 7}},
    "area": {"type": "TestMeshArea", "inputs": {"mesh": "g.mesh"}}}})";
  Graph g = parseGraph(text, "");
  RunOptions o;
  o.cacheDir = t / "cache";
  Value fresh;
  {
    Engine e(g, o);
    e.run();
    fresh = e.output("g", "mesh");
  }
  Engine e2(g, o);
  e2.run();
  Value loaded = e2.output("g", "mesh");  // from disk this time
  ByteWriter a, b;
  serializeMesh(*fresh.as<Mesh>(), a);
  serializeMesh(*loaded.as<Mesh>(), b);
  EXPECT_EQ(a.bytes(), b.bytes());
  EXPECT_EQ(loaded.as<Mesh>()->faceCount(), 98u);
  EXPECT_DOUBLE_EQ(e2.output("area", "out").as<Table>()->data["value"].get<double>(), 49.0);
}

TEST(Engine, WideGraphsScheduleEveryNodeExactlyOnce) {
  // Many cheap roots, their consumers later in topological order: a scheduler that scanned for
  // roots while tasks already ran would see finished roots' consumers at zero and launch them twice.
  const int n = 1500;
  std::string text = R"({"version": 1, "nodes": {)";
  for (int i = 0; i < n; ++i) {
    std::string k = std::to_string(i);
    text += (i ? "," : "") + std::string("\"a") + k + "\": {\"type\": \"TestNumber\", \"params\": {\"value\": " + k + "}}";
    text += ",\"b" + k + "\": {\"type\": \"TestAdd\", \"inputs\": {\"a\": \"a" + k + ".out\"}}";
  }
  text += "}}";
  Graph g = parseGraph(text, "");
  for (int rep = 0; rep < 10; ++rep) {
    RunOptions o;
    o.threads = 2;
    Engine e(g, o);
    RunReport r = e.run();
    ASSERT_EQ(r.computed(), 2 * n);
    EXPECT_DOUBLE_EQ(e.output("b" + std::to_string(n - 1), "out").as<Table>()->data["value"].get<double>(), n - 1.0);
  }
}

TEST(Engine, ReadyNodesOnTheLongestPathStartFirst) {
  // A chain m0 -> m1 -> m2 -> m3 and independent roots a0 a1 a2 x0 x1, all roots ready at the start: on one
  // thread each chain node on a strictly longer remaining path starts before any other root. Node order is
  // a0 a1 a2 m0 .. x1 (sorted keys), so neither index / FIFO order (a0 first) nor LIFO order (x1 first)
  // would pass; values are unaffected.
  std::string text = R"({"version": 1, "nodes": {
             "m0": {"type": "TestNumber", "params": {"value": 1}},
             "m1": {"type": "TestAdd", "inputs": {"a": "m0.out"}},
             "m2": {"type": "TestAdd", "params": {"scale": 2}, "inputs": {"a": "m1.out"}},
             "m3": {"type": "TestAdd", "params": {"scale": 3}, "inputs": {"a": "m2.out"}})";
  const char* roots[] = {"a0", "a1", "a2", "x0", "x1"};
  for (int i = 0; i < 5; ++i)
    text += std::string(",\"") + roots[i] + "\": {\"type\": \"TestNumber\", \"params\": {\"value\": " + std::to_string(10 + i) + "}}";
  text += "}}";
  Graph g = parseGraph(text, "");
  RunOptions o;
  o.threads = 1;
  std::vector<std::string> started;
  o.onEvent = [&](const RunEvent& ev) {
    if (ev.kind == RunEvent::NodeStart) started.push_back(ev.node);
  };
  Engine e(g, o);
  RunReport r = e.run();
  ASSERT_EQ(r.computed(), 9);
  ASSERT_EQ(started.size(), 9u);
  // m0, m1, m2 have remaining paths of 4, 3, 2 nodes against 1 for every other ready node (m3 then ties with
  // the roots, and ties go by node order).
  EXPECT_EQ(std::vector<std::string>(started.begin(), started.begin() + 3), (std::vector<std::string>{"m0", "m1", "m2"}));
  EXPECT_DOUBLE_EQ(e.output("m3", "out").as<Table>()->data["value"].get<double>(), 6.0);
}

// Per-item cache (ComputeContext::cachedItem): when a node recomputes, only the items whose keys
// changed are computed again; the result equals a cold run; a corrupt item is a warning and is
// recomputed; a memory-only run computes every item.
TEST(Cache, PerItemCacheRecomputesOnlyChangedItems) {
  TempDir t;
  const char* text = R"({"version": 1, "vars": {"salt": 0}, "nodes": {
    "items": {"type": "TestItems", "params": {"count": 5, "salt": "${salt}"}}}})";
  GraphRun r1 = runText(text, t / "cache", {{"salt", "0"}});
  EXPECT_EQ(r1.rep.find("items")->itemsComputed, 5);
  EXPECT_EQ(r1.rep.find("items")->itemsCached, 0);
  GraphRun r2 = runText(text, t / "cache", {{"salt", "3"}});
  const NodeRunRecord* n = r2.rep.find("items");
  EXPECT_EQ(n->status, "computed");
  EXPECT_EQ(n->itemsComputed, 1);  // only item 0 depends on salt
  EXPECT_EQ(n->itemsCached, 4);
  EXPECT_EQ(r2.rep.toJson()["nodes"][0]["items"]["cached"], 4);

  // The same value as a cold run with salt 3 (memory-only: computes all 5 items).
  Graph g = parseGraph(text, "", {{"salt", "3"}});
  RunOptions o;
  Engine cold(g, o);
  RunReport rc = cold.run();
  EXPECT_EQ(rc.find("items")->itemsComputed, 5);
  Graph g2 = parseGraph(text, "", {{"salt", "3"}});
  RunOptions o2;
  o2.cacheDir = t / "cache";
  Engine warm(g2, o2);
  warm.run();
  EXPECT_EQ(cold.output("items", "out").as<Table>()->data, warm.output("items", "out").as<Table>()->data);
  EXPECT_EQ(cold.output("items", "out").as<Table>()->data["value"].get<double>(), 3.0 + 10 + 20 + 30 + 40);

  // Corrupt every item entry: a warning per corrupt item, all recomputed, same value.
  int corrupted = 0;
  for (auto& e : fs::recursive_directory_iterator(t / "cache/items")) {
    if (!e.is_regular_file()) continue;
    std::string b = slurp(e.path().string());
    b[b.size() - 1] ^= 0x21;
    spit(e.path().string(), b);
    ++corrupted;
  }
  EXPECT_EQ(corrupted, 6);  // 5 items with salt 0 + the new item 0
  GraphRun r3 = runText(text, t / "cache", {{"salt", "-1"}});  // node recomputes; items 1..4 corrupt
  EXPECT_EQ(r3.rep.find("items")->itemsComputed, 5);
  int warned = 0;
  for (auto& w : r3.rep.warnings) warned += w.find("corrupt cache item") != std::string::npos;
  EXPECT_EQ(warned, 4);
}
