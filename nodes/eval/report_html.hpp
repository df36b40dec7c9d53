// Evaluation report of a LoD chain against its reference (issue 8; Loubet & Neyret 2017, Fig. 12:
// "occlusion errors were measured in image space", and Fig. 13/14: hybrid vs mesh-only vs volume-only).
//
// Rows: one per level x method, holding the CompareRenders averages (mean over cameras of the
// coverage error, coverage bias and colour error), the method's compact byte size (same accounting
// as the LoD chain: Fig. 12 / Sec. 6.3), and the PNG paths of its renders, coverage-difference heat
// maps and the level's reference renders. From the rows:
//   evalCsv  -> eval.csv   (level,resolution,method,coverage_error,coverage_bias,color_error,bytes;
//                           numbers printed with 17 significant digits: they round-trip exactly)
//   evalJson -> eval.json  (the same rows, plus the goal checks below)
//   reportHtml -> report.html: self-contained apart from the PNGs it references by relative URL;
//     summary table, goal checks, inline SVG plots (coverage error, |bias|, colour error and bytes vs
//     level), then per level its table and an image grid (reference / each method, heat maps below).
//     An inline script marks the page when every image has loaded (html data-images="ok N"), or lists
//     the failed ones (data-images="missing K of N" and a visible banner).
// Goals (issue 8): for the primary method (ours), per level coverage_error <= goal_coverage_error and
// |coverage_bias| <= goal_bias; at the goal_coarsest coarsest levels, coverage_error <= goal_ratio x the
// smallest coverage_error among the baseline methods present at that level (the mesh-only baselines).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace lodgraph::eval {

struct EvalRow {
  int level = 0;
  double resolution = 0;  // r_k, world units
  std::string method;
  double coverageError = 0, coverageBias = 0, colorError = 0;  // CompareRenders mean over cameras
  std::optional<double> bytes;                                  // compact bytes; empty: unknown
  std::vector<double> cameraCoverageError;                      // per camera (CompareRenders cameras[])
  std::vector<std::string> renders, heatmaps, reference;        // PNG paths, one per camera (may be empty)
};

struct ReportOptions {
  std::string title = "lodgraph evaluation";
  std::string primary = "ours";
  std::vector<std::string> baselines = {"meshopt", "sloppy"};
  double goalCoverageError = 0.05, goalBias = 0.05, goalRatio = 0.2;
  int goalCoarsest = 3;
  std::vector<int> cameras;  // camera indices shown in the image grids; empty = all
};

nlohmann::json rowToJson(const EvalRow& r);
// Throws InputError (naming `where`) on a malformed row.
EvalRow rowFromJson(const nlohmann::json& j, const std::string& where);

// Rows sorted by level (stable: methods keep their order of appearance). Throws InputError on a
// duplicate (level, method).
std::vector<EvalRow> sortedRows(std::vector<EvalRow> rows);

std::string evalCsv(const std::vector<EvalRow>& rows);
nlohmann::json goalChecks(const std::vector<EvalRow>& rows, const ReportOptions& o);
nlohmann::json evalJson(const std::vector<EvalRow>& rows, const ReportOptions& o);
// Image paths are written relative to reportDir (the directory report.html is written to; both
// absolute, or both relative to the same working directory).
std::string reportHtml(const std::vector<EvalRow>& rows, const ReportOptions& o, const std::string& reportDir);

// URL of `target` relative to directory `fromDir`, percent-encoded (RFC 3986 path characters kept).
std::string relativeUrl(const std::string& target, const std::string& fromDir);
std::string htmlEscape(const std::string& s);
// Parses "all" / "" (empty vector) or a comma list of non-negative ints; throws ParamError(param).
std::vector<int> parseCameraList(const std::string& s, const std::string& param);

}  // namespace lodgraph::eval
