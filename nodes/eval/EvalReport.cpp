// EvalReport node: the evaluation report of issue 8 (Loubet & Neyret 2017, Fig. 12: occlusion error
// measured in image space; Fig. 13/14: hybrid vs mesh-only and volume-only LoDs).
#include "eval/EvalReport.hpp"

#include <filesystem>
#include <sstream>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

namespace {

std::vector<std::string> commaList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t a = item.find_first_not_of(' '), b = item.find_last_not_of(' ');
    if (a != std::string::npos) out.push_back(item.substr(a, b - a + 1));
  }
  return out;
}

}  // namespace

NodeType makeEvalReportNodeType() {
  NodeType t;
  t.name = "EvalReport";
  t.version = 1;
  t.category = "eval";
  t.doc =
      "Writes the appearance evaluation of a LoD chain (issue 8; Loubet & Neyret 2017, Fig. 12) from the rows folded by "
      "EvalReportRow: <dir>/eval.csv and <dir>/eval.json (one row per level x method: level, resolution, method, "
      "coverage_error, coverage_bias, color_error, bytes; numbers round-trip exactly; eval.json adds the goal checks) "
      "and <dir>/report.html: goal checks, the table, inline SVG plots of coverage error, |bias|, colour error and "
      "bytes vs level, and per level its table and an image grid (reference / each method's shaded render, "
      "coverage-difference heat maps below), referencing the PNGs written by Render and CompareRenders by relative "
      "URL (self-contained otherwise; keep the PNGs under `dir` to move the folder). The page sets "
      "data-images=\"ok N\" on <html> once every image loaded, else shows a banner naming the missing ones. Goals: "
      "for `primary`, coverage_error <= goal_coverage_error and |coverage_bias| <= goal_bias at every level, and at "
      "the goal_levels coarsest levels coverage_error <= goal_ratio x the best of the `baselines`.";
  t.inputs = {{"rows", "Table", "EvalReportRow.rows of the last level (all levels and methods)."}};
  t.outputs = {{"files", "Files", "<dir>/report.html, <dir>/eval.csv, <dir>/eval.json."},
               {"table", "Table", "The content of eval.json (rows and goal checks)."}};
  t.params = {
      pathParam("dir", nullptr, "Output directory of report.html, eval.csv and eval.json (required)."),
      stringParam("title", "lodgraph evaluation", "Page title (e.g. the input asset's name)."),
      stringParam("primary", "ours", "The method the goals apply to (highlighted). Default ours."),
      stringParam("baselines", "meshopt,sloppy",
                  "Comma list of the methods the ratio goal compares against (the best of those present at a level). "
                  "Default meshopt,sloppy (the mesh-only baselines)."),
      floatParam("goal_coverage_error", 0.05, 0.0, 1.0, "coverage", "Goal: maximum coverage error per level. Default 0.05."),
      floatParam("goal_bias", 0.05, 0.0, 1e6, "fraction", "Goal: maximum |coverage bias| per level. Default 0.05 (5%)."),
      floatParam("goal_ratio", 0.2, 0.0, 1e6, "ratio",
                 "Goal: maximum coverage error relative to the best baseline at the coarsest levels. Default 0.2 (1/5)."),
      intParam("goal_levels", 3, 0, 64, "levels", "Number of coarsest levels the ratio goal applies to. Default 3."),
      stringParam("cameras", "all",
                  "Cameras shown in the per-level image grids: all, or a comma list of indices (e.g. 0,8); indices a "
                  "level does not have are left out. Default all."),
  };
  t.validate = [](const Json& p) {
    if (p.at("dir").get<std::string>().empty()) throw ParamError("dir", "must not be empty");
    if (p.at("primary").get<std::string>().empty()) throw ParamError("primary", "must not be empty");
    (void)eval::parseCameraList(p.at("cameras").get<std::string>(), "cameras");
  };
  t.compute = [](ComputeContext& c) {
    auto in = c.requireInput<Table>("rows");
    if (!in->data.is_object() || !in->data.contains("eval_rows") || !in->data["eval_rows"].is_array())
      throw InputError("input 'rows' has no eval_rows array (connect EvalReportRow.rows)");
    std::vector<eval::EvalRow> rows;
    const Json& jr = in->data["eval_rows"];
    for (size_t i = 0; i < jr.size(); ++i) rows.push_back(eval::rowFromJson(jr[i], "rows/eval_rows/" + std::to_string(i)));
    if (rows.empty()) throw InputError("input 'rows' holds no rows");
    rows = eval::sortedRows(std::move(rows));

    eval::ReportOptions o;
    o.title = c.getString("title");
    o.primary = c.getString("primary");
    o.baselines = commaList(c.getString("baselines"));
    o.goalCoverageError = c.getFloat("goal_coverage_error");
    o.goalBias = c.getFloat("goal_bias");
    o.goalRatio = c.getFloat("goal_ratio");
    o.goalCoarsest = int(c.getInt("goal_levels"));
    o.cameras = eval::parseCameraList(c.getString("cameras"), "cameras");

    const std::filesystem::path dir(c.getString("dir"));
    size_t outside = 0;
    for (auto& r : rows)
      for (auto* v : {&r.renders, &r.heatmaps, &r.reference})
        for (auto& p : *v)
          if (eval::relativeUrl(p, dir.string()).rfind("..", 0) == 0 || std::filesystem::path(eval::relativeUrl(p, dir.string())).is_absolute())
            ++outside;
    if (outside)
      c.log().warn(std::to_string(outside) + " image(s) are outside " + dir.string() +
                   ": report.html links them by relative path, so keep the folders together");

    Json j = eval::evalJson(rows, o);
    auto files = std::make_shared<FileSet>();
    files->files.push_back({(dir / "report.html").string(), eval::reportHtml(rows, o, dir.string())});
    files->files.push_back({(dir / "eval.csv").string(), eval::evalCsv(rows)});
    files->files.push_back({(dir / "eval.json").string(), j.dump(2) + "\n"});
    auto tab = std::make_shared<Table>();
    tab->data = std::move(j);
    c.output<FileSet>("files", std::shared_ptr<const FileSet>(files));
    c.output<Table>("table", std::shared_ptr<const Table>(tab));
  };
  return t;
}

static const bool kRegistered = registerNode(makeEvalReportNodeType());

}  // namespace lodgraph
