// Evaluation report (issue 8; Loubet & Neyret 2017, Fig. 12 image-space occlusion error, Fig. 13/14
// hybrid vs mesh-only / volume-only comparisons). Conventions: report_html.hpp.
#include "eval/report_html.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include "lodgraph/error.hpp"

namespace lodgraph::eval {

using Json = nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string num17(double v) { return fmt("%.17g", v); }

std::string bytesCell(const std::optional<double>& b) {
  if (!b) return "";
  if (*b >= 0 && *b < 9007199254740992.0 && std::floor(*b) == *b) return fmt("%.0f", *b);
  return num17(*b);
}

std::string humanBytes(double b) {
  if (b < 1024) return fmt("%.0f B", b);
  if (b < 1024.0 * 1024) return fmt("%.1f KiB", b / 1024);
  if (b < 1024.0 * 1024 * 1024) return fmt("%.2f MiB", b / (1024.0 * 1024));
  return fmt("%.2f GiB", b / (1024.0 * 1024 * 1024));
}

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) {
    if (c == '"') o += '"';
    o += c;
  }
  return o + "\"";
}

double requireNumber(const Json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number())
    throw InputError(std::string("eval row: '") + key + "' must be a number", where);
  return j[key].get<double>();
}

std::vector<std::string> stringList(const Json& j, const char* key, const std::string& where) {
  std::vector<std::string> out;
  if (!j.contains(key)) return out;
  if (!j[key].is_array()) throw InputError(std::string("eval row: '") + key + "' must be an array of paths", where);
  for (auto& e : j[key]) {
    if (!e.is_string()) throw InputError(std::string("eval row: '") + key + "' must be an array of paths", where);
    out.push_back(e.get<std::string>());
  }
  return out;
}

const char* kPalette[] = {"#d62728", "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                          "#7f7f7f", "#bcbd22"};

std::vector<std::string> methodOrder(const std::vector<EvalRow>& rows, const ReportOptions& o) {
  std::vector<std::string> m;
  for (auto& r : rows)
    if (std::find(m.begin(), m.end(), r.method) == m.end()) m.push_back(r.method);
  // The primary method first (its colour is always the first of the palette).
  auto it = std::find(m.begin(), m.end(), o.primary);
  if (it != m.end()) std::rotate(m.begin(), it, it + 1);
  return m;
}

std::vector<int> levelList(const std::vector<EvalRow>& rows) {
  std::set<int> s;
  for (auto& r : rows) s.insert(r.level);
  return {s.begin(), s.end()};
}

const EvalRow* findRow(const std::vector<EvalRow>& rows, int level, const std::string& method) {
  for (auto& r : rows)
    if (r.level == level && r.method == method) return &r;
  return nullptr;
}

// ---- inline SVG line plots ------------------------------------------------------------------------

struct Series {
  std::string name, color;
  std::vector<std::pair<double, double>> pts;  // (level, value)
};

double niceStep(double range, int ticks) {
  double raw = range / ticks;
  if (!(raw > 0)) return 1;
  double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string svgPlot(const std::string& title, const std::vector<Series>& series, bool logY,
                    const std::function<std::string(double)>& tick, const std::function<std::string(double)>& value,
                    double goal = -1) {
  const double W = 430, H = 270, ml = 70, mr = 14, mt = 30, mb = 44;
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (auto& s : series)
    for (auto& [x, y] : s.pts) {
      if (!std::isfinite(y) || (logY && !(y > 0))) continue;
      xmin = std::min(xmin, x), xmax = std::max(xmax, x);
      ymin = std::min(ymin, y), ymax = std::max(ymax, y);
    }
  if (goal > 0) ymin = std::min(ymin, goal), ymax = std::max(ymax, goal);
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" width=\"" << W << "\" height=\"" << H
    << "\" viewBox=\"0 0 " << W << " " << H << "\" role=\"img\" aria-label=\"" << htmlEscape(title) << "\">";
  o << "<rect x=\"0\" y=\"0\" width=\"" << W << "\" height=\"" << H << "\" fill=\"#fff\"/>";
  o << "<text x=\"" << W / 2 << "\" y=\"18\" text-anchor=\"middle\" class=\"pt\">" << htmlEscape(title) << "</text>";
  if (xmin > xmax) {
    o << "<text x=\"" << W / 2 << "\" y=\"" << H / 2 << "\" text-anchor=\"middle\">no data</text></svg>";
    return o.str();
  }
  if (xmin == xmax) xmin -= 0.5, xmax += 0.5;
  double y0, y1;
  std::vector<double> ticks;
  if (logY) {
    y0 = std::pow(10.0, std::floor(std::log10(ymin)));
    y1 = std::pow(10.0, std::ceil(std::log10(ymax)));
    if (y1 <= y0) y1 = y0 * 10;
    for (double t = y0; t <= y1 * 1.0001; t *= 10) ticks.push_back(t);
  } else {
    y0 = std::min(0.0, ymin);
    double step = niceStep(std::max(ymax - y0, 1e-12), 5);
    y1 = y0 + step * std::ceil((ymax - y0) / step);
    if (y1 <= y0) y1 = y0 + step;
    for (double t = y0; t <= y1 + step * 1e-6; t += step) ticks.push_back(t);
  }
  auto X = [&](double x) { return ml + (x - xmin) / (xmax - xmin) * (W - ml - mr); };
  auto Y = [&](double y) {
    double f = logY ? (std::log10(y) - std::log10(y0)) / (std::log10(y1) - std::log10(y0)) : (y - y0) / (y1 - y0);
    return H - mb - f * (H - mt - mb);
  };
  for (double t : ticks) {
    o << "<line x1=\"" << ml << "\" x2=\"" << W - mr << "\" y1=\"" << Y(t) << "\" y2=\"" << Y(t)
      << "\" stroke=\"#e4e4e4\"/>";
    o << "<text x=\"" << ml - 6 << "\" y=\"" << Y(t) + 4 << "\" text-anchor=\"end\" class=\"tk\">" << htmlEscape(tick(t))
      << "</text>";
  }
  for (int l = int(std::ceil(xmin)); l <= int(std::floor(xmax)); ++l)
    o << "<text x=\"" << X(l) << "\" y=\"" << H - mb + 16 << "\" text-anchor=\"middle\" class=\"tk\">" << l << "</text>";
  o << "<text x=\"" << (ml + W - mr) / 2 << "\" y=\"" << H - 8 << "\" text-anchor=\"middle\" class=\"tk\">level k</text>";
  o << "<line x1=\"" << ml << "\" x2=\"" << ml << "\" y1=\"" << mt << "\" y2=\"" << H - mb << "\" stroke=\"#444\"/>";
  o << "<line x1=\"" << ml << "\" x2=\"" << W - mr << "\" y1=\"" << H - mb << "\" y2=\"" << H - mb << "\" stroke=\"#444\"/>";
  if (goal > 0)
    o << "<line x1=\"" << ml << "\" x2=\"" << W - mr << "\" y1=\"" << Y(goal) << "\" y2=\"" << Y(goal)
      << "\" stroke=\"#444\" stroke-dasharray=\"5 4\"><title>goal " << htmlEscape(value(goal)) << "</title></line>";
  for (auto& s : series) {
    std::ostringstream pl;
    int n = 0;
    for (auto& [x, y] : s.pts) {
      if (!std::isfinite(y) || (logY && !(y > 0))) continue;
      pl << (n++ ? " " : "") << X(x) << "," << Y(y);
    }
    if (n > 1)
      o << "<polyline fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"2\" points=\"" << pl.str() << "\"/>";
    for (auto& [x, y] : s.pts) {
      if (!std::isfinite(y) || (logY && !(y > 0))) continue;
      o << "<circle cx=\"" << X(x) << "\" cy=\"" << Y(y) << "\" r=\"3.5\" fill=\"" << s.color << "\"><title>"
        << htmlEscape(s.name) << ", level " << x << ": " << htmlEscape(value(y)) << "</title></circle>";
    }
  }
  o << "</svg>";
  return o.str();
}

const char* kStyle = R"CSS(
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:24px 32px;color:#222;background:#fafafa}
h1{font-size:22px;margin:0 0 4px}h2{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}
p.sub{color:#555;max-width:70em;margin:4px 0 12px}
table.data{border-collapse:collapse;background:#fff;margin:6px 0 10px}
table.data th,table.data td{border:1px solid #d8d8d8;padding:3px 9px;text-align:right;font-variant-numeric:tabular-nums}
table.data th{background:#f0f0f0;text-align:center}table.data td.m,table.data td.t{text-align:left}
tr.primary td{background:#fff8e0;font-weight:600}td.fail{color:#b00000;background:#ffe3e3!important}
td.ok{color:#0a6b1f}span.sw{display:inline-block;width:12px;height:12px;border-radius:2px;margin-right:5px;vertical-align:-1px}
.legend span.item{margin-right:16px;white-space:nowrap}.plots{display:flex;flex-wrap:wrap;gap:10px}
svg.plot{border:1px solid #ddd}svg .pt{font-size:13px;font-weight:600}svg .tk{font-size:11px;fill:#444}
table.grid{border-collapse:collapse;margin:8px 0 18px}table.grid td{vertical-align:top;padding:3px 5px;text-align:center}
table.grid img{width:200px;image-rendering:pixelated;border:1px solid #ccc;background:#fff;display:block}
table.grid .cap{font-size:12px;color:#333;max-width:200px}table.grid th{font-size:13px;padding:2px 5px}
table.grid td.rowlab{font-size:12px;color:#555;text-align:right;vertical-align:middle;max-width:90px}
.banner{background:#b00000;color:#fff;padding:8px 12px;margin:10px 0;border-radius:3px}
.heatlegend{display:inline-block;width:160px;height:10px;background:linear-gradient(90deg,#0000ff,#fff,#ff0000);border:1px solid #aaa;vertical-align:middle}
)CSS";

const char* kScript = R"JS(
(function () {
  function check() {
    var imgs = document.images, bad = [];
    for (var i = 0; i < imgs.length; i++) {
      var im = imgs[i];
      if (!(im.complete && im.naturalWidth > 0)) bad.push(im.getAttribute('src'));
    }
    var root = document.documentElement;
    if (bad.length === 0) {
      root.setAttribute('data-images', 'ok ' + imgs.length);
    } else {
      root.setAttribute('data-images', 'missing ' + bad.length + ' of ' + imgs.length);
      var b = document.getElementById('image-status');
      b.hidden = false;
      b.textContent = bad.length + ' of ' + imgs.length + ' image(s) failed to load: ' + bad.join(', ');
    }
  }
  window.addEventListener('load', check);
})();
)JS";

}  // namespace

std::string htmlEscape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string relativeUrl(const std::string& target, const std::string& fromDir) {
  fs::path t = fs::path(target).lexically_normal();
  fs::path d = fs::path(fromDir.empty() ? std::string(".") : fromDir).lexically_normal();
  if (t.is_absolute() != d.is_absolute()) {
    t = fs::absolute(t).lexically_normal();
    d = fs::absolute(d).lexically_normal();
  }
  fs::path rel = t.lexically_relative(d);
  std::string p = rel.empty() ? t.generic_string() : rel.generic_string();
  std::string o;
  for (unsigned char c : p) {
    if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~' || c == '/') {
      o += char(c);
    } else {
      char b[4];
      std::snprintf(b, sizeof b, "%%%02X", c);
      o += b;
    }
  }
  return o;
}

std::vector<int> parseCameraList(const std::string& s, const std::string& param) {
  std::vector<int> out;
  if (s.empty() || s == "all") return out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t a = item.find_first_not_of(' '), b = item.find_last_not_of(' ');
    if (a == std::string::npos) throw ParamError(param, "empty entry in camera list '" + s + "' (expected e.g. 0,8 or all)");
    item = item.substr(a, b - a + 1);
    if (item.find_first_not_of("0123456789") != std::string::npos || item.size() > 6)
      throw ParamError(param, "'" + item + "' is not a camera index (expected e.g. 0,8 or all)");
    out.push_back(std::stoi(item));
  }
  return out;
}

Json rowToJson(const EvalRow& r) {
  return {{"level", r.level},
          {"resolution", r.resolution},
          {"method", r.method},
          {"coverage_error", r.coverageError},
          {"coverage_bias", r.coverageBias},
          {"color_error", r.colorError},
          {"bytes", r.bytes ? Json(*r.bytes) : Json(nullptr)},
          {"camera_coverage_error", r.cameraCoverageError},
          {"renders", r.renders},
          {"heatmaps", r.heatmaps},
          {"reference", r.reference}};
}

EvalRow rowFromJson(const Json& j, const std::string& where) {
  if (!j.is_object()) throw InputError("eval row: expected an object", where);
  EvalRow r;
  if (!j.contains("level") || !j["level"].is_number_integer() || j["level"].get<int64_t>() < 0)
    throw InputError("eval row: 'level' must be a non-negative integer", where);
  r.level = j["level"].get<int>();
  r.resolution = requireNumber(j, "resolution", where);
  if (!j.contains("method") || !j["method"].is_string() || j["method"].get<std::string>().empty())
    throw InputError("eval row: 'method' must be a non-empty string", where);
  r.method = j["method"].get<std::string>();
  r.coverageError = requireNumber(j, "coverage_error", where);
  r.coverageBias = requireNumber(j, "coverage_bias", where);
  r.colorError = requireNumber(j, "color_error", where);
  if (j.contains("bytes") && !j["bytes"].is_null()) r.bytes = requireNumber(j, "bytes", where);
  if (j.contains("camera_coverage_error")) {
    if (!j["camera_coverage_error"].is_array()) throw InputError("eval row: 'camera_coverage_error' must be an array", where);
    for (auto& v : j["camera_coverage_error"]) {
      if (!v.is_number()) throw InputError("eval row: 'camera_coverage_error' must hold numbers", where);
      r.cameraCoverageError.push_back(v.get<double>());
    }
  }
  r.renders = stringList(j, "renders", where);
  r.heatmaps = stringList(j, "heatmaps", where);
  r.reference = stringList(j, "reference", where);
  return r;
}

std::vector<EvalRow> sortedRows(std::vector<EvalRow> rows) {
  std::stable_sort(rows.begin(), rows.end(), [](const EvalRow& a, const EvalRow& b) { return a.level < b.level; });
  std::set<std::pair<int, std::string>> seen;
  for (auto& r : rows)
    if (!seen.insert({r.level, r.method}).second)
      throw InputError("eval rows: level " + std::to_string(r.level) + " has method '" + r.method + "' twice");
  return rows;
}

std::string evalCsv(const std::vector<EvalRow>& rows) {
  std::string o = "level,resolution,method,coverage_error,coverage_bias,color_error,bytes\n";
  for (auto& r : rows)
    o += std::to_string(r.level) + "," + num17(r.resolution) + "," + csvField(r.method) + "," + num17(r.coverageError) + "," +
         num17(r.coverageBias) + "," + num17(r.colorError) + "," + bytesCell(r.bytes) + "\n";
  return o;
}

Json goalChecks(const std::vector<EvalRow>& rows, const ReportOptions& o) {
  Json g;
  g["primary"] = o.primary;
  g["baselines"] = o.baselines;
  g["thresholds"] = {{"coverage_error", o.goalCoverageError},
                     {"abs_coverage_bias", o.goalBias},
                     {"ratio_to_best_baseline", o.goalRatio},
                     {"ratio_levels", o.goalCoarsest}};
  const auto levels = levelList(rows);
  std::vector<int> withPrimary;
  for (int l : levels)
    if (findRow(rows, l, o.primary)) withPrimary.push_back(l);
  std::set<int> coarsest;
  for (size_t i = withPrimary.size() > size_t(std::max(0, o.goalCoarsest)) ? withPrimary.size() - size_t(o.goalCoarsest) : 0;
       i < withPrimary.size(); ++i)
    coarsest.insert(withPrimary[i]);
  bool all = !withPrimary.empty();
  Json lv = Json::array(), missing = Json::array();
  for (int l : levels) {
    const EvalRow* p = findRow(rows, l, o.primary);
    if (!p) {
      missing.push_back(l);
      all = false;
      continue;
    }
    Json e;
    e["level"] = l;
    e["coverage_error"] = p->coverageError;
    e["coverage_error_ok"] = p->coverageError <= o.goalCoverageError;
    e["coverage_bias"] = p->coverageBias;
    e["bias_ok"] = std::abs(p->coverageBias) <= o.goalBias;
    all = all && e["coverage_error_ok"].get<bool>() && e["bias_ok"].get<bool>();
    e["ratio_checked"] = coarsest.count(l) > 0;
    const EvalRow* best = nullptr;
    for (auto& b : o.baselines)
      if (const EvalRow* r = findRow(rows, l, b); r && (!best || r->coverageError < best->coverageError)) best = r;
    e["baseline"] = best ? Json(best->method) : Json(nullptr);
    e["baseline_coverage_error"] = best ? Json(best->coverageError) : Json(nullptr);
    double ratio = !best ? NAN : best->coverageError > 0 ? p->coverageError / best->coverageError
                                 : (p->coverageError == 0 ? 0.0 : INFINITY);
    e["ratio"] = std::isfinite(ratio) ? Json(ratio) : Json(nullptr);
    if (coarsest.count(l)) {
      if (!best) {
        e["ratio_ok"] = nullptr;  // no baseline at this level: not checked, reported
        all = false;
      } else {
        e["ratio_ok"] = ratio <= o.goalRatio;
        all = all && e["ratio_ok"].get<bool>();
      }
    } else {
      e["ratio_ok"] = nullptr;
    }
    lv.push_back(e);
  }
  g["levels"] = lv;
  g["levels_without_primary"] = missing;
  g["all_ok"] = all;
  return g;
}

Json evalJson(const std::vector<EvalRow>& rows, const ReportOptions& o) {
  Json j;
  j["version"] = 1;
  j["title"] = o.title;
  j["columns"] = {"level", "resolution", "method", "coverage_error", "coverage_bias", "color_error", "bytes"};
  Json rs = Json::array();
  for (auto& r : rows)
    rs.push_back({{"level", r.level},
                  {"resolution", r.resolution},
                  {"method", r.method},
                  {"coverage_error", r.coverageError},
                  {"coverage_bias", r.coverageBias},
                  {"color_error", r.colorError},
                  {"bytes", r.bytes ? Json(*r.bytes) : Json(nullptr)}});
  j["rows"] = rs;
  j["goals"] = goalChecks(rows, o);
  return j;
}

std::string reportHtml(const std::vector<EvalRow>& rows, const ReportOptions& o, const std::string& reportDir) {
  const auto methods = methodOrder(rows, o);
  const auto levels = levelList(rows);
  std::map<std::string, std::string> color;
  for (size_t i = 0; i < methods.size(); ++i) color[methods[i]] = kPalette[i % (sizeof kPalette / sizeof *kPalette)];
  const Json goals = goalChecks(rows, o);
  std::map<int, Json> goalAt;
  for (auto& e : goals["levels"]) goalAt[e["level"].get<int>()] = e;
  auto swatch = [&](const std::string& m) {
    return "<span class=\"sw\" style=\"background:" + color[m] + "\"></span>" + htmlEscape(m);
  };

  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\" data-images=\"pending\">\n<head>\n<meta charset=\"utf-8\">\n<title>"
    << htmlEscape(o.title) << "</title>\n<style>" << kStyle << "</style>\n</head>\n<body>\n";
  h << "<h1>" << htmlEscape(o.title) << "</h1>\n";
  h << "<p class=\"sub\">" << levels.size() << " level(s) &times; " << methods.size()
    << " method(s), rendered with the same cameras as the reference at each level's resolution r<sub>k</sub> "
       "(pixel footprint = r<sub>k</sub>). <b>coverage error</b> = mean |&alpha;<sub>ref</sub> &minus; "
       "&alpha;<sub>LoD</sub>| over the pixels covered by either; <b>coverage bias</b> = (&Sigma;&alpha;<sub>LoD</sub> "
       "&minus; &Sigma;&alpha;<sub>ref</sub>) / &Sigma;&alpha;<sub>ref</sub> (negative: the LoD is too transparent); "
       "<b>colour error</b> = mean absolute difference of un-premultiplied linear RGB where both are covered; all "
       "averaged over cameras. <b>bytes</b> = compact storage (mesh: 12 B/vertex + 28 B/triangle; voxels: 16 B + "
       "index). Files: <a href=\"eval.csv\">eval.csv</a>, <a href=\"eval.json\">eval.json</a>.</p>\n";
  h << "<div id=\"image-status\" class=\"banner\" hidden></div>\n";
  h << "<p class=\"sub\">Contents: <a href=\"#goals\">goals</a> &middot; <a href=\"#summary\">table</a> &middot; "
       "<a href=\"#plots\">plots</a>";
  for (int l : levels) h << " &middot; <a href=\"#lod" << l << "\">LoD " << l << "</a>";
  h << "</p>\n";
  h << "<p class=\"legend\">";
  for (auto& m : methods) h << "<span class=\"item\">" << swatch(m) << "</span>";
  h << "</p>\n";

  // Goals
  h << "<h2 id=\"goals\">Goals for &ldquo;" << htmlEscape(o.primary) << "&rdquo;</h2>\n";
  h << "<p class=\"sub\">coverage error &le; " << fmt("%.3g", o.goalCoverageError) << " and |bias| &le; "
    << fmt("%.3g", o.goalBias * 100) << "% at every level; at the " << o.goalCoarsest
    << " coarsest levels at most " << fmt("%.3g", o.goalRatio) << " &times; the best baseline's coverage error (baselines: ";
  for (size_t i = 0; i < o.baselines.size(); ++i) h << (i ? ", " : "") << htmlEscape(o.baselines[i]);
  h << "). Overall: <b id=\"goals-overall\">" << (goals["all_ok"].get<bool>() ? "all met" : "not all met") << "</b>.</p>\n";
  h << "<table class=\"data\" id=\"goal-table\"><tr><th>level</th><th>coverage error</th><th>coverage bias</th>"
       "<th>best baseline</th><th>its coverage error</th><th>ratio</th></tr>\n";
  for (auto& e : goals["levels"]) {
    auto okCls = [](const Json& v) { return v.is_null() ? "" : v.get<bool>() ? " class=\"ok\"" : " class=\"fail\""; };
    h << "<tr><td>" << e["level"].get<int>() << "</td><td" << okCls(e["coverage_error_ok"]) << ">"
      << fmt("%.4f", e["coverage_error"].get<double>()) << "</td><td" << okCls(e["bias_ok"]) << ">"
      << fmt("%+.2f%%", e["coverage_bias"].get<double>() * 100) << "</td><td class=\"m\">"
      << (e["baseline"].is_null() ? std::string("&ndash;") : htmlEscape(e["baseline"].get<std::string>())) << "</td><td>"
      << (e["baseline_coverage_error"].is_null() ? std::string("&ndash;") : fmt("%.4f", e["baseline_coverage_error"].get<double>()))
      << "</td><td" << okCls(e["ratio_ok"]) << ">"
      << (!e["ratio"].is_null() ? fmt("%.3f", e["ratio"].get<double>())
                                : e["baseline"].is_null() ? std::string("&ndash;") : std::string("&infin;"))
      << (e["ratio_checked"].get<bool>() ? "" : " <small>(not a goal level)</small>") << "</td></tr>\n";
  }
  h << "</table>\n";

  // Summary table: one row per level x method (the CSV).
  auto rowCells = [&](const EvalRow& r, bool withLevel) {
    std::ostringstream c;
    const bool prim = r.method == o.primary;
    const Json* g = prim && goalAt.count(r.level) ? &goalAt[r.level] : nullptr;
    c << "<tr class=\"" << (prim ? "primary" : "row") << "\">";
    if (withLevel) c << "<td>" << r.level << "</td><td>" << fmt("%.6g", r.resolution) << "</td>";
    c << "<td class=\"m\">" << swatch(r.method) << "</td>";
    c << "<td" << (g && !(*g)["coverage_error_ok"].get<bool>() ? " class=\"fail\"" : "") << ">"
      << fmt("%.4f", r.coverageError) << "</td>";
    c << "<td" << (g && !(*g)["bias_ok"].get<bool>() ? " class=\"fail\"" : "") << ">"
      << fmt("%+.2f%%", r.coverageBias * 100) << "</td>";
    c << "<td>" << fmt("%.4f", r.colorError) << "</td>";
    if (r.bytes) c << "<td title=\"" << bytesCell(r.bytes) << " bytes\">" << humanBytes(*r.bytes) << "</td>";
    else c << "<td>&ndash;</td>";
    const EvalRow* p = findRow(rows, r.level, o.primary);
    if (p && p->bytes && r.bytes && *p->bytes > 0) c << "<td>" << fmt("%.2f", *r.bytes / *p->bytes) << "</td>";
    else c << "<td>&ndash;</td>";
    c << "</tr>\n";
    return c.str();
  };
  const std::string head = "<th>method</th><th>coverage error</th><th>coverage bias</th><th>colour error</th><th>bytes</th>"
                           "<th>bytes / " + htmlEscape(o.primary) + "</th></tr>\n";
  h << "<h2 id=\"summary\">Table</h2>\n<table class=\"data\" id=\"eval-table\"><tr><th>level</th><th>r<sub>k</sub></th>" << head;
  for (auto& r : rows) h << rowCells(r, true);
  h << "</table>\n";

  // Plots
  auto series = [&](const std::function<double(const EvalRow&)>& f, bool needBytes) {
    std::vector<Series> s;
    for (auto& m : methods) {
      Series se{m, color[m], {}};
      for (auto& r : rows)
        if (r.method == m && (!needBytes || r.bytes)) se.pts.push_back({double(r.level), f(r)});
      s.push_back(se);
    }
    return s;
  };
  auto g3 = [](double v) { return fmt("%.3g", v); };
  auto pct = [](double v) { return fmt("%.3g%%", v * 100); };
  h << "<h2 id=\"plots\">Error and size vs level</h2>\n<div class=\"plots\">\n";
  h << svgPlot("coverage error vs level", series([](const EvalRow& r) { return r.coverageError; }, false), false, g3, g3,
               o.goalCoverageError)
    << "\n";
  h << svgPlot("|coverage bias| vs level", series([](const EvalRow& r) { return std::abs(r.coverageBias); }, false), false,
               pct, pct, o.goalBias)
    << "\n";
  h << svgPlot("colour error vs level", series([](const EvalRow& r) { return r.colorError; }, false), false, g3, g3) << "\n";
  h << svgPlot("bytes vs level (log scale)", series([](const EvalRow& r) { return *r.bytes; }, true), true,
               [](double v) {  // decade ticks in decimal units: 1 B, 10 B, ..., 1 kB, 10 kB, ...
                 const char* u[] = {"B", "kB", "MB", "GB", "TB"};
                 int e = int(std::lround(std::log10(v))), k = std::min(4, std::max(0, e / 3));
                 return fmt("%.0f ", std::pow(10.0, e - 3 * k)) + u[k];
               },
               [](double v) { return humanBytes(v); })
    << "\n</div>\n";

  // Per level: table + image grid.
  for (int l : levels) {
    std::vector<const EvalRow*> lr;
    for (auto& m : methods)
      if (const EvalRow* r = findRow(rows, l, m)) lr.push_back(r);
    h << "<h2 id=\"lod" << l << "\">LoD " << l << " &mdash; r<sub>" << l << "</sub> = " << fmt("%.6g", lr[0]->resolution)
      << "</h2>\n";
    h << "<table class=\"data level-table\"><tr>" << head;
    for (auto* r : lr) h << rowCells(*r, false);
    h << "</table>\n";
    std::vector<std::string> ref;
    for (auto* r : lr)
      if (!r->reference.empty()) {
        ref = r->reference;
        break;
      }
    size_t ncam = ref.size();
    for (auto* r : lr) ncam = std::max({ncam, r->renders.size(), r->heatmaps.size()});
    if (ncam == 0) continue;
    std::vector<int> cams = o.cameras;
    if (cams.empty())
      for (size_t c = 0; c < ncam; ++c) cams.push_back(int(c));
    h << "<table class=\"grid\"><tr><th></th><th>reference</th>";
    for (auto* r : lr) h << "<th>" << swatch(r->method) << "</th>";
    h << "</tr>\n";
    auto img = [&](const std::vector<std::string>& v, size_t c, const std::string& alt, const std::string& cap) {
      if (c >= v.size()) return std::string("<td><span class=\"cap\">(not rendered)</span></td>");
      return "<td><a href=\"" + relativeUrl(v[c], reportDir) + "\"><img src=\"" + relativeUrl(v[c], reportDir) + "\" alt=\"" +
             htmlEscape(alt) + "\"></a><div class=\"cap\">" + cap + "</div></td>";
    };
    for (int c : cams) {
      if (size_t(c) >= ncam) continue;  // fewer cameras at this level than requested: listed in the caption row
      h << "<tr><td class=\"rowlab\">camera " << c << "<br>shaded</td>"
        << img(ref, size_t(c), "reference, LoD " + std::to_string(l) + ", camera " + std::to_string(c), "reference");
      for (auto* r : lr) {
        std::string cap = htmlEscape(r->method);
        if (size_t(c) < r->cameraCoverageError.size()) cap += ": cov. err. " + fmt("%.4f", r->cameraCoverageError[size_t(c)]);
        h << img(r->renders, size_t(c), r->method + ", LoD " + std::to_string(l) + ", camera " + std::to_string(c), cap);
      }
      h << "</tr>\n<tr><td class=\"rowlab\">camera " << c
        << "<br>coverage difference<br><span class=\"heatlegend\" style=\"width:70px\"></span><br>less &middot; more</td><td></td>";
      for (auto* r : lr)
        h << img(r->heatmaps, size_t(c), r->method + " coverage difference, LoD " + std::to_string(l) + ", camera " + std::to_string(c),
                 "&alpha;<sub>LoD</sub> &minus; &alpha;<sub>ref</sub>");
      h << "</tr>\n";
    }
    h << "</table>\n";
  }
  h << "<p class=\"sub\">Heat maps: <span class=\"heatlegend\"></span> blue = the LoD covers less than the reference, white = "
       "equal, red = more. Generated by lodgraph (Loubet &amp; Neyret 2017, Fig. 12 image-space occlusion error).</p>\n";
  h << "<script>" << kScript << "</script>\n</body>\n</html>\n";
  return h.str();
}

}  // namespace lodgraph::eval
