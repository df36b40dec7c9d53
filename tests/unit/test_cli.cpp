// The lodgraph executable: exit codes, Ctrl-C, concurrent runs on one cache, plugins, generated
// schema/docs equal to the committed ones, the run log.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

using lodgraph::test::slurp;
using lodgraph::test::spit;

struct Result {
  int code;
  std::string out, err;
};

// Runs the CLI with the test plugin; captures stdout/stderr.
Result cli(const std::string& args, const std::string& dir, bool testPlugin = true) {
  std::string o = dir + "/stdout.txt", e = dir + "/stderr.txt";
  std::string cmd = std::string(LODGRAPH_CLI) + (testPlugin ? std::string(" --plugin ") + LODGRAPH_TEST_PLUGIN_DIR + "/testnodes.so" : "") +
                    " " + args + " >" + o + " 2>" + e;
  int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(o), slurp(e)};
}

const char* kGraph = R"({
  "version": 1,
  "vars": {"out": "out", "delay": 0},
  "nodes": {
    "a": {"type": "TestNumber", "params": {"value": 4, "delay_ms": "${delay}"}},
    "b": {"type": "TestAdd", "params": {"scale": 2}, "inputs": {"a": "a.out"}},
    "w": {"type": "TestWrite", "params": {"path": "${out}/r.txt"}, "inputs": {"a": "b.out"}}
  }
})";

}  // namespace

// The executables' allocator (CMakeLists.txt, LODGRAPH_TBBMALLOC): the CLI and this test binary link the same
// lodgraph_allocator target, and --version names the allocator malloc actually resolves to at run time.
TEST(Cli, VersionNamesTheAllocatorInUse) {
#ifdef LODGRAPH_TBBMALLOC
  const std::string expected = "tbbmalloc";
#else
  const std::string expected = "system";
#endif
  EXPECT_EQ(std::string(lodgraph::allocatorName()), expected);
  TempDir t;
  const Result r = cli("--version", t.str(), false);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("(allocator " + expected + ")"), std::string::npos) << r.out;
}

TEST(Cli, RunValidateAndExitCodes) {
  TempDir t;
  spit(t / "g.json", kGraph);
  auto r = cli("run " + (t / "g.json") + " --cache " + (t / "c") + " --set out=" + (t / "o"), t.str());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(t / "o/r.txt"), "{\"value\":8.0}\n");
  EXPECT_NE(r.err.find("[computed] a"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("outputs in: " + (t / "o")), std::string::npos) << r.err;
  r = cli("run " + (t / "g.json") + " --cache " + (t / "c") + " --set out=" + (t / "o") + " --log-json " + (t / "log.json"), t.str());
  EXPECT_EQ(r.code, 0);
  auto log = nlohmann::json::parse(slurp(t / "log.json"));
  EXPECT_EQ(log["computed"], 0);
  EXPECT_EQ(log["cached"], 3);

  EXPECT_EQ(cli("validate " + (t / "g.json"), t.str()).code, 0);
  EXPECT_EQ(cli("frobnicate", t.str()).code, 1);             // usage
  EXPECT_EQ(cli("run", t.str()).code, 1);                    // usage: missing graph
  spit(t / "bad.json", R"({"version": 1, "nodes": {"a": {"type": "TestNumber", "params": {"value": "x"}}}})");
  r = cli("run " + (t / "bad.json") + " --set out=" + (t / "o2"), t.str());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/nodes/a/params/value: expected a float"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(t / "o2"));
  spit(t / "fail.json", R"({"version": 1, "nodes": {"a": {"type": "TestNumber"},
      "b": {"type": "TestAdd", "params": {"fail": true}, "inputs": {"a": "a.out"}}}})");
  r = cli("run " + (t / "fail.json") + " --no-cache", t.str());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("error: /nodes/b: input.txt:3: deliberate failure"), std::string::npos) << r.err;
  // Output failure: the destination is a directory that cannot be created (a file is in the way).
  spit(t / "blocker", "x");
  r = cli("run " + (t / "g.json") + " --no-cache --set out=" + (t / "blocker"), t.str());
  EXPECT_EQ(r.code, 4) << r.err;
}

TEST(Cli, CtrlCExits130AndWritesNothing) {
  TempDir t;
  spit(t / "g.json", kGraph);
  std::string cmd = std::string(LODGRAPH_CLI) + " --plugin " + LODGRAPH_TEST_PLUGIN_DIR + "/testnodes.so run " + (t / "g.json") +
                    " --cache " + (t / "c") + " --set out=" + (t / "o") + " --set delay=20000";
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int fd = open((t / "err.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), (char*)nullptr);
    _exit(127);
  }
  // Wait until node a has started, then interrupt.
  for (int i = 0; i < 200 && slurp(t / "err.txt").find("[start]") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(t / "err.txt");
  EXPECT_FALSE(fs::exists(t / "o"));
  // The next run completes normally.
  EXPECT_EQ(cli("run " + (t / "g.json") + " --cache " + (t / "c") + " --set out=" + (t / "o"), t.str()).code, 0);
  EXPECT_EQ(slurp(t / "o/r.txt"), "{\"value\":8.0}\n");
}

TEST(Cli, TwoConcurrentRunsShareOneCacheDir) {
  TempDir t;
  spit(t / "g.json", kGraph);
  std::string base = std::string(LODGRAPH_CLI) + " --plugin " + LODGRAPH_TEST_PLUGIN_DIR + "/testnodes.so run " + (t / "g.json") +
                     " -q --cache " + (t / "c") + " --set delay=300";
  for (int round = 0; round < 3; ++round) {
    std::string a = base + " --set out=" + (t / ("oa" + std::to_string(round))) + " --set delay=" + std::to_string(300 + round);
    std::string b = base + " --set out=" + (t / ("ob" + std::to_string(round))) + " --set delay=" + std::to_string(300 + round);
    int rc = std::system(("(" + a + ") & (" + b + ") & wait").c_str());
    EXPECT_EQ(rc, 0);
    EXPECT_EQ(slurp(t / ("oa" + std::to_string(round)) + "/r.txt"), "{\"value\":8.0}\n");
    EXPECT_EQ(slurp(t / ("ob" + std::to_string(round)) + "/r.txt"), "{\"value\":8.0}\n");
  }
  // No temp files left behind and every entry is readable: a third run is fully cached.
  for (auto& e : fs::recursive_directory_iterator(t / "c")) EXPECT_EQ(e.path().filename().string().rfind(".tmp", 0), std::string::npos);
  auto r = cli("run " + (t / "g.json") + " --cache " + (t / "c") + " --set delay=302 --set out=" + (t / "oa2") + " --log-json " + (t / "l.json"), t.str());
  EXPECT_EQ(r.code, 0);
  auto log = nlohmann::json::parse(slurp(t / "l.json"));
  EXPECT_EQ(log["computed"], 0) << r.err;
  EXPECT_TRUE(log["warnings"].empty());
}

TEST(Cli, PluginLoadsAndMismatchedAbiIsRefused) {
  TempDir t;
  std::string plugin = std::string(LODGRAPH_EXAMPLE_PLUGIN_DIR) + "/transform.so";
  ASSERT_TRUE(fs::exists(plugin));
  auto r = cli("--plugin " + plugin + " nodes", t.str(), false);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("TransformMesh"), std::string::npos);
  // Through LODGRAPH_PLUGIN_PATH too.
  r = cli("nodes", t.str(), false);
  EXPECT_EQ(r.out.find("TransformMesh"), std::string::npos);
  std::string cmd = "LODGRAPH_PLUGIN_PATH=" + std::string(LODGRAPH_EXAMPLE_PLUGIN_DIR) + " " + LODGRAPH_CLI + " nodes > " + (t / "n.txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_NE(slurp(t / "n.txt").find("TransformMesh"), std::string::npos);
  // A graph using the plugin node runs (examples/plugins/transform.graph.json).
  std::string ex = std::string(LODGRAPH_SOURCE_DIR) + "/examples/plugins/transform.graph.json";
  r = cli("--plugin " + plugin + " run " + ex + " --no-cache --set out=" + (t / "po"), t.str(), false);
  ASSERT_EQ(r.code, 0) << r.err;
  auto info = nlohmann::json::parse(slurp(t / "po/info.json"));
  // A 100 cm cube scaled to metres: area 6 m^2, rotated 90 degrees about Z then lifted by 1.
  EXPECT_NEAR(info["area"].get<double>(), 6.0, 1e-9);
  EXPECT_NEAR(info["bounds_min"][0].get<double>(), -1.0, 1e-9);
  EXPECT_NEAR(info["bounds_max"][1].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(info["bounds_min"][2].get<double>(), 1.0, 1e-9);
  // ABI mismatch.
  r = cli("--plugin " + std::string(LODGRAPH_TEST_PLUGIN_DIR) + "/bad_abi.so nodes", t.str(), false);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("plugin ABI mismatch: built for lodgraph plugin ABI 999"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad_abi.so"), std::string::npos);
  r = cli("--plugin " + (t / "missing.so") + " nodes", t.str(), false);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("plugin not found"), std::string::npos);
}

TEST(Cli, CommittedSchemaAndDocsEqualGenerated) {
  TempDir t;
  auto r = cli("schema", t.str(), false);
  ASSERT_EQ(r.code, 0);
  EXPECT_EQ(nlohmann::json::parse(r.out), nlohmann::json::parse(slurp(std::string(LODGRAPH_SOURCE_DIR) + "/schemas/graph.schema.json")))
      << "schemas/graph.schema.json is stale: run `lodgraph schema > schemas/graph.schema.json`";
  r = cli("nodes --markdown", t.str(), false);
  ASSERT_EQ(r.code, 0);
  EXPECT_EQ(r.out, slurp(std::string(LODGRAPH_SOURCE_DIR) + "/nodes/README.md"))
      << "nodes/README.md is stale: run `lodgraph nodes --markdown > nodes/README.md`";
  r = cli("nodes --json", t.str(), false);
  ASSERT_EQ(r.code, 0);
  auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.is_array());
  for (auto& n : j)
    for (auto& p : n["params"]) EXPECT_FALSE(p["doc"].get<std::string>().empty()) << n["type"] << "." << p["name"];
}

TEST(Cli, EveryExampleGraphValidates) {
  TempDir t;
  int n = 0;
  for (auto& e : fs::recursive_directory_iterator(std::string(LODGRAPH_SOURCE_DIR) + "/examples")) {
    if (e.path().string().size() < 11 || e.path().string().substr(e.path().string().size() - 11) != ".graph.json") continue;
    ++n;
    // Graphs that leave their input mesh to the caller (vars.input == "") are validated with a small mesh.
    auto doc = nlohmann::json::parse(slurp(e.path().string()));
    std::string extra;
    if (doc.contains("vars") && doc["vars"].value("input", std::string("-")).empty())
      extra = std::string(" --set input=") + LODGRAPH_SOURCE_DIR + "/examples/plugins/cube.obj";
    // Graphs whose default input is a shared asset need ../shared (always present in CI).
    if (doc.contains("vars") && doc["vars"].value("input", std::string()).find("/shared/") != std::string::npos &&
        !fs::exists(lodgraph::test::sharedDir())) {
      std::cout << "[  SKIPPED ] " << e.path() << ": missing folder " << lodgraph::test::sharedDir() << "\n";
      continue;
    }
    auto r = cli("--plugin " + std::string(LODGRAPH_EXAMPLE_PLUGIN_DIR) + " validate " + e.path().string() + extra, t.str(), false);
    EXPECT_EQ(r.code, 0) << e.path() << ": " << r.err;
  }
  EXPECT_GT(n, 0);
}
