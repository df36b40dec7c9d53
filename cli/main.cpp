// lodgraph command-line interface.
//
// Exit codes: 0 ok, 1 usage, 2 invalid graph or input, 3 compute failure, 4 output failure,
// 130 interrupted.
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <set>

#include <CLI/CLI.hpp>

#include "builtin.hpp"
#include "eval_command.hpp"
#include "lod_command.hpp"
#include "lodgraph/lodgraph.hpp"

namespace fs = std::filesystem;
using namespace lodgraph;

namespace {

std::atomic<bool> gCancel{false};

void onSigint(int) {
  if (gCancel.exchange(true)) _exit(kExitInterrupted);  // second Ctrl-C: leave now
}

const char* kExitHelp =
    "Exit codes: 0 ok, 1 usage, 2 invalid graph or input, 3 compute failure, 4 output failure, 130 interrupted.";

struct Console {
  int verbosity = 1;  // 0 quiet, 1 normal, 2 verbose
  bool tty = isatty(STDERR_FILENO);
  std::mutex m;
  bool barShown = false;
  std::map<std::string, int> lastPercent;
  void clearBar() {
    if (barShown) {
      std::fprintf(stderr, "\r\033[K");
      barShown = false;
    }
  }
  void line(const std::string& s) {
    clearBar();
    std::fprintf(stderr, "%s\n", s.c_str());
  }
  void onEvent(const RunEvent& e) {
    switch (e.kind) {
      case RunEvent::NodeStart:
        if (verbosity >= 1) line("[start]    " + e.node + "  (" + e.message + ")");
        break;
      case RunEvent::NodeFinish:
        if (verbosity >= 1 && e.record) {
          char buf[64];
          std::snprintf(buf, sizeof buf, "%8.3fs", e.record->seconds);
          line(std::string(e.record->status == "cached" ? "[cached]   " : "[computed] ") + e.node + "  " + buf +
               (e.record->status == "computed" ? "  why: " + e.record->reason : ""));
        }
        break;
      case RunEvent::Progress: {
        if (verbosity < 1 || e.progress < 0) break;
        int pct = int(e.progress * 100.f);
        int& last = lastPercent[e.node];
        if (tty) {
          if (pct == last) break;
          last = pct;
          int w = 30, fill = pct * w / 100;
          std::fprintf(stderr, "\r\033[K%-24s [%s%s] %3d%%", e.node.c_str(), std::string(fill, '#').c_str(),
                       std::string(w - fill, '.').c_str(), pct);
          barShown = true;
        } else if (pct / 25 != last / 25 || (last < 0 && pct > 0)) {  // plain lines every 25%
          last = pct;
          line("[progress] " + e.node + "  " + std::to_string(pct) + "%");
        }
        break;
      }
      case RunEvent::Warning: line("warning: " + e.node + ": " + e.message); break;
      case RunEvent::Info:
        if (verbosity >= 2) line("info: " + e.node + ": " + e.message);
        break;
      case RunEvent::FileWritten:
        if (verbosity >= 2) line("[output]   " + e.message);
        break;
    }
  }
};

std::map<std::string, std::string> parseSets(const std::vector<std::string>& sets) {
  std::map<std::string, std::string> out;
  for (auto& s : sets) {
    auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw CLI::ValidationError("--set", "expected name=value, got '" + s + "'");
    out[s.substr(0, eq)] = s.substr(eq + 1);
  }
  return out;
}

int reportError(const std::exception_ptr& ep, Json* log) {
  try {
    std::rethrow_exception(ep);
  } catch (const ValidationError& e) {
    for (auto& d : e.diagnostics()) std::fprintf(stderr, "error: %s%s\n", e.where().empty() ? "" : (e.where() + ": ").c_str(), d.str().c_str());
    if (log) {
      (*log)["error"] = e.located();
      for (auto& d : e.diagnostics()) (*log)["diagnostics"].push_back({{"pointer", d.pointer}, {"message", d.message}});
    }
    return e.exitCode();
  } catch (const Cancelled& e) {
    std::fprintf(stderr, "interrupted: no output written\n");
    if (log) (*log)["error"] = "interrupted";
    return kExitInterrupted;
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.located().c_str());
    if (log) (*log)["error"] = e.located();
    return e.exitCode();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    if (log) (*log)["error"] = e.what();
    return kExitCompute;
  }
}

void loadPlugins(const std::vector<std::string>& plugins) {
  if (const char* p = std::getenv("LODGRAPH_PLUGIN_PATH")) loadPluginPath(p);
  for (auto& p : plugins) loadPlugin(p);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lodgraph: hybrid mesh + volume levels of detail (Loubet & Neyret 2017) as a node graph.\n" +
               std::string(kExitHelp)};
  app.footer(kExitHelp);
  // Usage errors are one line, like every other error ("error: <what>"), so scripts can grep them.
  app.failure_message([](const CLI::App*, const CLI::Error& e) { return "error: " + std::string(e.what()) + " (see --help)\n"; });
  app.set_version_flag("--version", std::string("lodgraph ") + versionString() + " (allocator " + allocatorName() + ")");
  app.require_subcommand(1);
  std::vector<std::string> plugins;
  app.add_option("--plugin", plugins, "Load node types from a plugin (.so or a directory of them); also LODGRAPH_PLUGIN_PATH")
      ->type_name("PATH");

  // run
  auto* run = app.add_subcommand("run", "Validate and run a graph file");
  std::string graphFile, cacheDir, logJson;
  bool noCache = false, verbose = false, quiet = false;
  std::vector<std::string> sets;
  int threads = 0;
  double memGb = 2.0;
  run->add_option("graph", graphFile, "Graph file (JSON)")->required();
  run->add_option("--cache", cacheDir, "Cache directory (default $LODGRAPH_CACHE, else ~/.cache/lodgraph)")->type_name("DIR");
  run->add_flag("--no-cache", noCache, "Do not read or write the on-disk cache");
  run->add_option("--set", sets, "Override a graph variable: name=value (repeatable)")->type_name("NAME=VALUE");
  run->add_option("--threads", threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 4096));
  run->add_option("--cache-memory", memGb, "In-memory cache budget in GiB")->check(CLI::Range(0.0, 1e6));
  run->add_flag("-v,--verbose", verbose, "Also print node info messages and every file written");
  run->add_flag("-q,--quiet", quiet, "Print errors only");
  run->add_option("--log-json", logJson, "Write the run log (per node: cached/computed, time, why) as JSON")->type_name("FILE");

  // validate
  auto* validate = app.add_subcommand("validate", "Validate a graph file without running it");
  std::string vgraph;
  std::vector<std::string> vsets;
  validate->add_option("graph", vgraph, "Graph file (JSON)")->required();
  validate->add_option("--set", vsets, "Override a graph variable: name=value")->type_name("NAME=VALUE");

  // nodes
  auto* nodes = app.add_subcommand("nodes", "List node types with their ports and params");
  bool asJson = false, asMarkdown = false;
  nodes->add_flag("--json", asJson, "As JSON");
  nodes->add_flag("--markdown", asMarkdown, "As the Markdown reference (nodes/README.md)");

  // schema
  auto* schema = app.add_subcommand("schema", "Print the JSON Schema (draft-07) of graph files");

  // lod: the main job
  LodCommand lod;
  auto* lodCmd = addLodCommand(app, lod);
  // eval: the appearance evaluation (issue 8)
  EvalCommand evalc;
  auto* evalCmd = addEvalCommand(app, evalc);
  for (auto* sc : {lodCmd, evalCmd}) {
    sc->add_option("--cache", cacheDir, "Cache directory (default $LODGRAPH_CACHE, else ~/.cache/lodgraph)")->type_name("DIR");
    sc->add_flag("--no-cache", noCache, "Do not read or write the on-disk cache");
    sc->add_option("--threads", threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 4096));
    sc->add_flag("-v,--verbose", verbose, "Also print node info messages and every file written");
    sc->add_flag("-q,--quiet", quiet, "Print errors only");
  }


  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : kExitUsage;
  }

  loadBuiltinNodes();
  std::signal(SIGINT, onSigint);
  std::signal(SIGTERM, onSigint);
  try {
    loadPlugins(plugins);
  } catch (...) {
    return reportError(std::current_exception(), nullptr);
  }

  if (*nodes) {
    if (asJson) std::cout << nodesJson().dump(2) << "\n";
    else if (asMarkdown) std::cout << nodesMarkdown();
    else std::cout << nodesText();
    return 0;
  }
  if (*schema) {
    std::cout << graphSchema().dump(2) << "\n";
    return 0;
  }
  if (*validate) {
    try {
      Graph g = loadGraph(vgraph, parseSets(vsets));
      std::fprintf(stderr, "%s: valid (%zu nodes)\n", vgraph.c_str(), g.nodes.size());
      return 0;
    } catch (const CLI::ValidationError& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return kExitUsage;
    } catch (...) {
      return reportError(std::current_exception(), nullptr);
    }
  }

  Console console;
  console.verbosity = quiet ? 0 : verbose ? 2 : 1;
  auto runOne = [&](const Graph& g, const std::string& log) -> int {
    RunOptions opts;
    opts.cacheDir = noCache ? std::string() : (cacheDir.empty() ? defaultCacheDir() : cacheDir);
    opts.threads = threads;
    opts.memoryBudget = size_t(memGb * double(size_t(1) << 30));
    opts.cancel = &gCancel;
    opts.onEvent = [&](const RunEvent& e) { console.onEvent(e); };
    Json logj;
    int rc = 0;
    try {
      Engine engine(g, opts);
      RunReport rep = engine.run();
      console.clearBar();
      logj = rep.toJson();
      if (console.verbosity >= 1) {
        std::fprintf(stderr, "done: %d computed, %d cached; %zu file(s) written, %zu unchanged\n", rep.computed(), rep.cached(),
                     rep.written.size(), rep.unchanged.size());
        std::set<std::string> dirs;
        for (auto* v : {&rep.written, &rep.unchanged})
          for (auto& f : *v) dirs.insert(fs::absolute(f).parent_path().lexically_normal().string());
        for (auto& d : dirs) std::fprintf(stderr, "outputs in: %s\n", d.c_str());
      }
    } catch (...) {
      console.clearBar();
      rc = reportError(std::current_exception(), &logj);
    }
    if (!log.empty()) {
      try {
        writeFileAtomic(log, logj.dump(2) + "\n");
      } catch (const Error& e) {
        std::fprintf(stderr, "error: %s\n", e.located().c_str());
        if (rc == 0) rc = kExitOutput;
      }
    }
    return rc;
  };

  if (*run) {
    try {
      Graph g = loadGraph(graphFile, parseSets(sets));
      return runOne(g, logJson);
    } catch (const CLI::ValidationError& e) {
      std::fprintf(stderr, "error: %s\n", e.what());
      return kExitUsage;
    } catch (...) {
      return reportError(std::current_exception(), nullptr);
    }
  }
  if (*lodCmd) {
    try {
      lod.cacheDir = noCache ? std::string() : (cacheDir.empty() ? defaultCacheDir() : cacheDir);
      return runLodCommand(lod, [&](const Graph& g) { return runOne(g, lod.logJson); });
    } catch (...) {
      return reportError(std::current_exception(), nullptr);
    }
  }
  if (*evalCmd) {
    try {
      evalc.quiet = quiet;
      evalc.cacheDir = noCache ? std::string() : (cacheDir.empty() ? defaultCacheDir() : cacheDir);
      return runEvalCommand(evalc, [&](const Graph& g) { return runOne(g, evalc.logJson); });
    } catch (...) {
      return reportError(std::current_exception(), nullptr);
    }
  }
  return kExitUsage;
}
