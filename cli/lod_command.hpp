// `lodgraph lod [INPUT] -o OUTDIR [--levels N] [--resolution R]`: the main job. Runs the default
// hybrid LoD chain graph (examples/tree/lod.graph.json, embedded at build time) on INPUT, or on
// lodgraph's own procedural tree (examples/tree/generate.graph.json) when no INPUT is given.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "lodgraph/graph.hpp"

struct LodCommand {
  std::string input;
  std::string outDir;
  int levels = 5;
  double resolution = 0;  // r0; 0: from the asset's size
  int voxels = 256;       // finest level: voxels along the bounding box's longest side (when r0 is not given)
  std::string graphFile;  // another chain graph instead of the embedded one
  std::vector<std::string> sets;
  std::string logJson;
  std::string cacheDir;  // the run's cache (set by main from --cache/--no-cache); empty: memory only
};

CLI::App* addLodCommand(CLI::App& app, LodCommand& cmd);
// `run` executes a graph and returns its exit code.
int runLodCommand(const LodCommand& cmd, const std::function<int(const lodgraph::Graph&)>& run);
