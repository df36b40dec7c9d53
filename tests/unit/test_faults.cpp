// Faults (issue #9 part A): kill -9 at seeded random points of a run, a full disk under the cache
// (injected ENOSPC, and a real tiny tmpfs when mountable), a read-only output directory.
//
// Invariants asserted: after a kill the next run completes, reuses every entry the killed run had
// finished (each node the killed run reported "[computed]" is "cached" in the next run.json), and
// its outputs equal a clean run's byte for byte; no temp file or undecodable entry is left in the
// cache or output dir. A write failure exits 4 with one error line naming the path and leaves no
// corrupt entry and no output file.
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "lodgraph/cache.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

using lodgraph::test::slurp;
using lodgraph::test::spit;

struct Result {
  int code;
  std::string err;
};

Result cli(const std::string& args, const std::string& errFile, const std::string& env = "") {
  std::string cmd = env + " " + std::string(LODGRAPH_CLI) + " " + args + " >/dev/null 2>" + errFile;
  int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(errFile)};
}

std::vector<std::string> errorLines(const std::string& s) {
  std::vector<std::string> r;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);)
    if (l.rfind("error: ", 0) == 0) r.push_back(l);
  return r;
}

// All regular files under dir (relative path -> bytes), except the run log (it holds timings).
std::map<std::string, std::string> tree(const std::string& dir) {
  std::map<std::string, std::string> m;
  if (!fs::exists(dir)) return m;
  for (auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) {
      std::string rel = fs::relative(e.path(), dir).string();
      if (rel != "run.json") m[rel] = slurp(e.path().string());
    }
  return m;
}

void expectNoTemps(const std::string& dir) {
  if (!fs::exists(dir)) return;
  for (auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << "temp file left: " << e.path();
}

// Every cache entry, item and record decodes.
void expectCacheValid(const std::string& dir) {
  expectNoTemps(dir);
  if (!fs::exists(dir)) return;
  for (auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    auto ext = e.path().extension();
    std::string bytes = slurp(e.path().string());
    if (ext == ".lgc") EXPECT_NO_THROW(lodgraph::Cache::decodeEntry(bytes)) << e.path();
    else if (ext == ".lgi") EXPECT_NO_THROW(lodgraph::Cache::decodePayload(bytes, nullptr)) << e.path();
    else if (ext == ".json") EXPECT_NO_THROW({ auto j = nlohmann::json::parse(bytes); (void)j; }) << e.path();
  }
}

// A small asset for the chain: lodgraph's procedural tree, scaled down (few leaves, small textures).
std::string makeSmallTree(const TempDir& t) {
  spit(t / "gen.json", R"({"version": 1, "nodes": {"tree": {"type": "GenerateTree", "params": {
      "dir": ")" + (t / "asset") + R"(", "branches": 4, "twigs": 2, "leaves_per_twig": 6, "texture_size": 32}}}})");
  auto r = cli("run " + (t / "gen.json") + " -q --no-cache", t / "gen.err");
  EXPECT_EQ(r.code, 0) << r.err;
  return t / "asset/tree.obj";
}

std::string chainArgs(const std::string& input, const std::string& out, const std::string& cache) {
  return "run " + std::string(LODGRAPH_SOURCE_DIR) + "/examples/tree/lod.graph.json --cache " + cache + " --set input=" + input +
         " --set out=" + out + " --set levels=2 --set rays=8 --set attribute_hits=4 --set r0=0.08 --threads 2 --log-json " +
         out + "/run.json";
}

pid_t spawn(const std::string& args, const std::string& errFile) {
  std::string cmd = "exec " + std::string(LODGRAPH_CLI) + " " + args + " >/dev/null 2>" + errFile;
  pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", cmd.c_str(), (char*)nullptr);
    _exit(127);
  }
  return pid;
}

// Nodes a run reported finished-and-computed on stderr ("[computed] id  ...").
std::set<std::string> reportedComputed(const std::string& err) {
  std::set<std::string> s;
  std::istringstream in(err);
  for (std::string l; std::getline(in, l);)
    if (l.rfind("[computed] ", 0) == 0) {
      std::istringstream ls(l.substr(11));
      std::string id;
      ls >> id;
      s.insert(id);
    }
  return s;
}

// Unmounts on scope exit (declared after the TempDir, so it runs before the directory is removed).
struct MountGuard {
  std::string path;
  ~MountGuard() {
    if (!path.empty()) umount2(path.c_str(), MNT_DETACH);
  }
};

}  // namespace

TEST(Faults, KillNineAtSeededRandomPointsThenRerunEqualsCleanRun) {
  TempDir t;
  std::string input = makeSmallTree(t);
  // Clean reference run (its own cache) and its duration.
  auto t0 = std::chrono::steady_clock::now();
  auto clean = cli(chainArgs(input, t / "clean", t / "clean_cache"), t / "clean.err");
  double T = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(clean.code, 0) << clean.err;
  auto ref = tree(t / "clean");
  ASSERT_GE(ref.size(), 6u);  // lod{0,1}.{ply,obj,mtl,vdb}, manifest.json
  std::printf("clean chain run: %.2f s, %zu output files\n", T, ref.size());

  std::mt19937_64 rng(20261212);  // the seeded, deterministic list of kill offsets (fractions of T)
  std::uniform_real_distribution<double> U(0.0, 1.1);
  int lateKills = 0, reusedTotal = 0;
  const int kTrials = 20;
  for (int trial = 0; trial < kTrials; ++trial) {
    double frac = U(rng);
    SCOPED_TRACE("trial " + std::to_string(trial) + ", kill at " + std::to_string(frac) + " T");
    std::string out = t / ("o" + std::to_string(trial)), cache = t / ("c" + std::to_string(trial));
    // One stderr file per trial: a kill before the shell opened it must not leave the previous trial's log.
    const std::string killedErr = t / ("killed" + std::to_string(trial) + ".err");
    pid_t pid = spawn(chainArgs(input, out, cache), killedErr);
    ASSERT_GT(pid, 0);
    int status = 0;
    bool reaped = false;
    if (trial % 2 == 0) {
      // Even trials: at a seeded fraction of the clean run's duration.
      std::this_thread::sleep_for(std::chrono::duration<double>(frac * T));
    } else {
      // Odd trials: right after the run reported its m-th computed node (m = 1..10), whatever the
      // machine's load, so late kills with finished nodes are always covered.
      const size_t m = 1 + size_t(trial / 2) % 10;
      auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
      while (reportedComputed(slurp(killedErr)).size() < m && std::chrono::steady_clock::now() < deadline) {
        if (waitpid(pid, &status, WNOHANG) == pid) {
          reaped = true;  // finished before the m-th node: nothing to kill
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
    if (!reaped) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
    }
    std::set<std::string> finished = reportedComputed(slurp(killedErr));

    auto again = cli(chainArgs(input, out, cache), t / "again.err");
    ASSERT_EQ(again.code, 0) << again.err;
    EXPECT_EQ(tree(out), ref) << "outputs differ from the clean run";
    auto log = nlohmann::json::parse(slurp(out + "/run.json"));
    std::map<std::string, std::string> status2;
    std::set<std::string> memoryPolicy;  // outputs never on disk by design: recomputed when a consumer needs them
    for (auto& n : log["nodes"]) {
      status2[n["id"]] = n["status"];
      const lodgraph::NodeType* type = lodgraph::NodeRegistry::instance().find(n["type"].get<std::string>());
      if (type && type->cachePolicy == lodgraph::CachePolicy::Memory) memoryPolicy.insert(n["id"]);
    }
    ASSERT_FALSE(memoryPolicy.empty()) << "PrefilterReplay (cache policy memory) not found in the registry";
    int finishedKept = 0;
    for (auto& id : finished) {
      if (memoryPolicy.count(id)) continue;
      EXPECT_EQ(status2[id], "cached") << id << " was finished by the killed run but recomputed";
      ++finishedKept;
    }
    EXPECT_EQ(log["cached"].get<int>() >= finishedKept, true);
    if (!finished.empty()) ++lateKills;
    reusedTotal += log["cached"].get<int>();
    EXPECT_TRUE(log["warnings"].empty()) << log["warnings"].dump();
    expectCacheValid(cache);
    expectNoTemps(out);
    std::error_code ec;
    fs::remove_all(cache, ec);
    fs::remove_all(out, ec);
  }
  std::printf("kill -9 trials: %d, with finished nodes before the kill: %d, cached nodes reused in re-runs: %d\n", kTrials,
              lateKills, reusedTotal);
  EXPECT_GE(lateKills, 5) << "too few kills came after a node finished: the offsets do not cover the run";
}

TEST(Faults, InjectedDiskFullInTheCacheIsExit4WithThePathAndNoCorruptEntry) {
  TempDir t;
  std::string input = makeSmallTree(t);
  spit(t / "g.json", R"({"version": 1, "nodes": {
    "read": {"type": "ReadMesh", "params": {"path": ")" + input + R"("}},
    "bake": {"type": "BakeAttributes", "inputs": {"mesh": "read.mesh"}},
    "info": {"type": "MeshInfo", "inputs": {"mesh": "bake.mesh"}},
    "json": {"type": "ExportJson", "params": {"path": ")" + (t / "out/info.json") + R"("}, "inputs": {"table": "info.info"}},
    "ply": {"type": "ExportPly", "params": {"path": ")" + (t / "out/baked.ply") + R"("}, "inputs": {"mesh": "bake.mesh"}}}})");
  auto clean = cli("run " + (t / "g.json") + " -q --cache " + (t / "clean_cache"), t / "e.txt");
  ASSERT_EQ(clean.code, 0) << clean.err;
  auto ref = tree(t / "out");
  fs::remove_all(t / "out");
  for (int n : {1, 2, 4, 7}) {
    SCOPED_TRACE("write " + std::to_string(n) + " fails");
    std::string cache = t / ("c" + std::to_string(n));
    auto r = cli("run " + (t / "g.json") + " -q --cache " + cache, t / "e.txt", "LODGRAPH_FAULT_CACHE_WRITE=" + std::to_string(n));
    EXPECT_EQ(r.code, 4) << r.err;
    auto lines = errorLines(r.err);
    ASSERT_EQ(lines.size(), 1u) << r.err;
    EXPECT_NE(lines[0].find(cache + "/"), std::string::npos) << lines[0];
    EXPECT_NE(lines[0].find("No space left on device"), std::string::npos) << lines[0];
    EXPECT_FALSE(fs::exists(t / "out")) << "outputs written although the run failed";
    expectCacheValid(cache);
    // The next run (space available again) completes and equals the clean run.
    auto again = cli("run " + (t / "g.json") + " -q --cache " + cache, t / "e.txt");
    EXPECT_EQ(again.code, 0) << again.err;
    EXPECT_EQ(tree(t / "out"), ref);
    expectCacheValid(cache);
    fs::remove_all(t / "out");
  }
}

TEST(Faults, RealFullTmpfsUnderTheCache) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs (the injected-ENOSPC test covers the logic)";
  TempDir t;
  std::string input = makeSmallTree(t);
  fs::create_directories(t / "small");
  if (mount("tmpfs", (t / "small").c_str(), "tmpfs", 0, "size=64k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  MountGuard guard{t / "small"};
  spit(t / "g.json", R"({"version": 1, "nodes": {
    "read": {"type": "ReadMesh", "params": {"path": ")" + input + R"("}},
    "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}},
    "json": {"type": "ExportJson", "params": {"path": ")" + (t / "out/info.json") + R"("}, "inputs": {"table": "info.info"}}}})");
  auto r = cli("run " + (t / "g.json") + " -q --cache " + (t / "small/cache"), t / "e.txt");
  EXPECT_EQ(r.code, 4) << r.err;
  auto lines = errorLines(r.err);
  EXPECT_EQ(lines.size(), 1u) << r.err;
  if (!lines.empty()) {
    EXPECT_NE(lines[0].find(t / "small/cache/"), std::string::npos) << lines[0];
    EXPECT_NE(lines[0].find("No space left on device"), std::string::npos) << lines[0];
  }
  EXPECT_FALSE(fs::exists(t / "out"));
  expectCacheValid(t / "small/cache");
}

TEST(Faults, ReadOnlyOutputDirectoryIsExit4WithThePath) {
  TempDir t;
  fs::create_directories(t / "ro/out");
  bool mounted = false;
  MountGuard guard;
  if (geteuid() == 0) {
    // Permission bits do not stop root: use a read-only tmpfs with the output dir in it.
    if (mount("tmpfs", (t / "ro").c_str(), "tmpfs", 0, "size=1m") != 0) GTEST_SKIP() << "cannot mount a tmpfs: " << std::strerror(errno);
    mounted = true;
    guard.path = t / "ro";
    fs::create_directories(t / "ro/out");
    ASSERT_EQ(mount("tmpfs", (t / "ro").c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=1m"), 0) << std::strerror(errno);
  } else {
    fs::permissions(t / "ro/out", fs::perms::owner_read | fs::perms::owner_exec);
  }
  spit(t / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  spit(t / "g.json", R"({"version": 1, "nodes": {
    "read": {"type": "ReadMesh", "params": {"path": ")" + (t / "tri.obj") + R"("}},
    "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}},
    "json": {"type": "ExportJson", "params": {"path": ")" + (t / "ro/out/info.json") + R"("}, "inputs": {"table": "info.info"}}}})");
  auto r = cli("run " + (t / "g.json") + " -q --cache " + (t / "cache"), t / "e.txt");
  EXPECT_EQ(r.code, 4) << r.err;
  auto lines = errorLines(r.err);
  ASSERT_EQ(lines.size(), 1u) << r.err;
  EXPECT_NE(lines[0].find(t / "ro/out/info.json"), std::string::npos) << lines[0];
  EXPECT_NE(lines[0].find("/nodes/json"), std::string::npos) << lines[0];
  EXPECT_TRUE(fs::is_empty(t / "ro/out"));
  expectCacheValid(t / "cache");
  if (!mounted) fs::permissions(t / "ro/out", fs::perms::owner_all);
}
