// `lodgraph eval [INPUT] -o OUTDIR [--levels N] [--voxels V | --resolution R] [--graph G] [--set k=v]`:
// the appearance evaluation of issue 8. Runs the evaluation graph (examples/eval/eval.graph.json,
// embedded at build time: the LoD chain plus reference / ours / baseline renders, CompareRenders and
// EvalReport) on INPUT, or on lodgraph's built-in procedural tree when no INPUT is given, and writes
// OUTDIR/report.html, OUTDIR/eval.csv and OUTDIR/eval.json.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "lodgraph/graph.hpp"

struct EvalCommand {
  std::string input;
  std::string outDir;
  int levels = 5;
  double resolution = 0;  // r0; 0: from the asset's size and --voxels
  int voxels = 256;
  std::string graphFile;  // another evaluation graph instead of the embedded one (same variables)
  std::vector<std::string> sets;
  std::string logJson;
  std::string cacheDir;  // the run's cache (set by main from --cache/--no-cache); empty: memory only
  bool quiet = false;  // -q: no summary table
};

CLI::App* addEvalCommand(CLI::App& app, EvalCommand& cmd);
// `run` executes a graph and returns its exit code.
int runEvalCommand(const EvalCommand& cmd, const std::function<int(const lodgraph::Graph&)>& run);
