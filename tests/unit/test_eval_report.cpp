// EvalReport / EvalReportRow (issue 8): eval.csv / eval.json carry exactly the CompareRenders numbers,
// the goal checks follow their definition, report.html loads every image in headless Chromium (and
// says so when one is missing), and `lodgraph eval` runs end to end on the built-in tree.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "eval/report_html.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace lodgraph;
using lodgraph::eval::EvalRow;
using lodgraph::test::TempDir;

namespace {

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::vector<std::string>> parseCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> row;
  std::string f;
  bool q = false;
  for (size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    if (q) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') f += '"', ++i;
      else if (c == '"') q = false;
      else f += c;
    } else if (c == '"') {
      q = true;
    } else if (c == ',') {
      row.push_back(f), f.clear();
    } else if (c == '\n') {
      row.push_back(f), f.clear();
      rows.push_back(row), row.clear();
    } else {
      f += c;
    }
  }
  return rows;
}

int countOf(const std::string& s, const std::string& needle) {
  int n = 0;
  for (size_t p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
  return n;
}

// Headless Chromium's DOM of a page after its load event (the page's script has run).
std::string chromiumDom(const fs::path& html) {
  fs::path out = html.parent_path() / "dom.txt";
  std::string cmd = "chromium --headless --disable-gpu --no-sandbox --allow-file-access-from-files "
                    "--virtual-time-budget=5000 --dump-dom 'file://" +
                    fs::absolute(html).string() + "' > '" + out.string() + "' 2>/dev/null";
  int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << cmd;
  std::string dom = readFile(out);
  fs::remove(out);
  return dom;
}

EvalRow row(int level, const std::string& method, double ce, double bias, std::optional<double> bytes = std::nullopt) {
  EvalRow r;
  r.level = level;
  r.resolution = 0.01 * std::pow(2.0, level);
  r.method = method;
  r.coverageError = ce;
  r.coverageBias = bias;
  r.colorError = ce / 3;
  r.bytes = bytes;
  return r;
}

// Axis-aligned box OBJ (12 triangles, outward winding).
void writeBox(const fs::path& p, double x0, double y0, double z0, double x1, double y1, double z1) {
  std::ofstream o(p);
  for (int i = 0; i < 8; ++i) o << "v " << (i & 1 ? x1 : x0) << " " << (i & 2 ? y1 : y0) << " " << (i & 4 ? z1 : z0) << "\n";
  const int q[6][4] = {{1, 3, 7, 5}, {2, 4, 8, 6}, {1, 5, 6, 2}, {3, 4, 8, 7}, {1, 2, 4, 3}, {5, 7, 8, 6}};
  for (auto& f : q) o << "f " << f[0] << " " << f[1] << " " << f[2] << "\nf " << f[0] << " " << f[2] << " " << f[3] << "\n";
}

// Two levels, two methods ("ours" = a slightly smaller box, "meshopt" = half of it) against a reference
// box, 6 axis cameras: the same wiring as examples/eval/eval.graph.json's report part.
std::string smallGraph() {
  return R"({"version": 1, "vars": {"dir": "", "levels": 2, "bad_pointer": "/faces", "b_renders": "render_b.files"},
  "nodes": {
    "ref": {"type": "ReadMesh", "params": {"path": "${dir}/ref.obj"}},
    "a": {"type": "ReadMesh", "params": {"path": "${dir}/a.obj"}},
    "b": {"type": "ReadMesh", "params": {"path": "${dir}/b.obj"}},
    "frame": {"type": "MeshInfo", "inputs": {"mesh": "ref.mesh"}},
    "ia": {"type": "MeshInfo", "inputs": {"mesh": "a.mesh"}},
    "ib": {"type": "MeshInfo", "inputs": {"mesh": "b.mesh"}},
    "report": {"type": "EvalReport", "params": {"dir": "${dir}/out", "title": "box <test> & co", "goal_levels": 1},
               "inputs": {"rows": "lod${levels-1}/row_b.rows"}}
  },
  "repeat": {"lod": {"count": "${levels}", "index": "k",
    "vars": {"px": "${0.04 * 2^k}", "d": "${dir}/out/lod${k}"},
    "carry": {"rows": {"init": "frame.info", "next": "row_b.rows"}},
    "nodes": {
      "render_ref": {"type": "Render", "params": {"path": "${d}/reference", "pixel_size": "${px}", "spp": 1, "views": "axes", "alpha": "faces"}, "inputs": {"mesh": "ref.mesh", "frame": "frame.info"}},
      "render_a": {"type": "Render", "params": {"path": "${d}/ours", "pixel_size": "${px}", "spp": 1, "views": "axes", "alpha": "faces"}, "inputs": {"mesh": "a.mesh", "frame": "frame.info"}},
      "render_b": {"type": "Render", "params": {"path": "${d}/meshopt", "pixel_size": "${px}", "spp": 1, "views": "axes", "alpha": "faces"}, "inputs": {"mesh": "b.mesh", "frame": "frame.info"}},
      "render_orbit": {"type": "Render", "params": {"path": "${d}/orbit", "pixel_size": "${px}", "spp": 1, "views": "orbit", "alpha": "faces"}, "inputs": {"mesh": "b.mesh", "frame": "frame.info"}},
      "cmp_a": {"type": "CompareRenders", "params": {"path": "${d}/diff_ours"}, "inputs": {"reference": "render_ref.images", "lod": "render_a.images"}},
      "cmp_b": {"type": "CompareRenders", "params": {"path": "${d}/diff_meshopt"}, "inputs": {"reference": "render_ref.images", "lod": "render_b.images"}},
      "row_a": {"type": "EvalReportRow", "params": {"method": "ours", "level": "${k}", "resolution": "${px}", "bytes_pointer": "/faces"},
                "inputs": {"previous": "${rows}", "compare": "cmp_a.table", "renders": "render_a.files", "heatmaps": "cmp_a.files", "reference": "render_ref.files", "bytes": "ia.info"}},
      "row_b": {"type": "EvalReportRow", "params": {"method": "meshopt", "level": "${k}", "resolution": "${px}", "bytes_pointer": "${bad_pointer}"},
                "inputs": {"previous": "row_a.rows", "compare": "cmp_b.table", "renders": "${b_renders}", "heatmaps": "cmp_b.files", "reference": "render_ref.files", "bytes": "ib.info"}}
    }}}})";
}

struct SmallRun {
  TempDir t;
  Json cmp[2][2];     // [level][method]
  double faces[2]{};  // MeshInfo faces of a, b
  Json reportTable;
  void run(const std::map<std::string, std::string>& extra = {}) {
    writeBox(t.path / "ref.obj", 0, 0, 0, 1, 1, 1);
    writeBox(t.path / "a.obj", 0.02, 0.02, 0.02, 0.97, 0.98, 0.97);
    writeBox(t.path / "b.obj", 0, 0, 0, 1, 0.5, 1);
    std::map<std::string, std::string> sets = {{"dir", t.str()}};
    for (auto& [k, v] : extra) sets[k] = v;
    Graph g = parseGraph(smallGraph(), "", sets);
    RunOptions o;
    Engine e(g, o);
    e.run();
    for (int l = 0; l < 2; ++l) {
      cmp[l][0] = e.output("lod" + std::to_string(l) + "/cmp_a", "table").as<Table>()->data;
      cmp[l][1] = e.output("lod" + std::to_string(l) + "/cmp_b", "table").as<Table>()->data;
    }
    faces[0] = e.output("ia", "info").as<Table>()->data["faces"].get<double>();
    faces[1] = e.output("ib", "info").as<Table>()->data["faces"].get<double>();
    reportTable = e.output("report", "table").as<Table>()->data;
  }
};

}  // namespace

TEST(EvalReport, CsvNumbersRoundTripExactlyAndQuoteNames) {
  std::vector<EvalRow> rows = {row(0, "ours", 0.1 + 0.2, -1.0 / 3.0, 123456789.0), row(0, "mesh, \"only\"", 1e-17, 2.5e-300),
                               row(1, "ours", 0.7, 0.0)};
  auto csv = parseCsv(eval::evalCsv(rows));
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0], (std::vector<std::string>{"level", "resolution", "method", "coverage_error", "coverage_bias", "color_error", "bytes"}));
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& c = csv[i + 1];
    ASSERT_EQ(c.size(), 7u);
    EXPECT_EQ(std::stoi(c[0]), rows[i].level);
    EXPECT_EQ(std::strtod(c[1].c_str(), nullptr), rows[i].resolution);
    EXPECT_EQ(c[2], rows[i].method);
    EXPECT_EQ(std::strtod(c[3].c_str(), nullptr), rows[i].coverageError);
    EXPECT_EQ(std::strtod(c[4].c_str(), nullptr), rows[i].coverageBias);
    EXPECT_EQ(std::strtod(c[5].c_str(), nullptr), rows[i].colorError);
    if (rows[i].bytes) EXPECT_EQ(std::strtod(c[6].c_str(), nullptr), *rows[i].bytes);
    else EXPECT_EQ(c[6], "");  // unknown bytes: an empty cell, never a made-up 0
  }
  EXPECT_EQ(csv[1][6], "123456789");
}

TEST(EvalReport, GoalChecksFollowTheirDefinition) {
  // 4 levels; goals at the 2 coarsest; baselines meshopt and sloppy (the best one counts).
  std::vector<EvalRow> rows;
  rows.push_back(row(0, "ours", 0.04, 0.01));     // ok
  rows.push_back(row(1, "ours", 0.06, -0.01));    // coverage error too high
  rows.push_back(row(2, "ours", 0.02, -0.08));    // bias too high; ratio 0.02 / min(0.3, 0.08) = 0.25 > 0.2
  rows.push_back(row(3, "ours", 0.01, 0.0));      // ratio 0.01 / 0.2 = 0.05
  rows.push_back(row(0, "meshopt", 0.001, 0.0));  // better than ours at level 0: not a goal level, no failure
  rows.push_back(row(2, "meshopt", 0.3, 0.0));
  rows.push_back(row(2, "sloppy", 0.08, 0.0));
  rows.push_back(row(3, "sloppy", 0.2, 0.0));
  rows.push_back(row(3, "volume", 0.001, 0.0));  // not a baseline of the ratio goal
  eval::ReportOptions o;
  o.goalCoarsest = 2;
  Json g = eval::goalChecks(eval::sortedRows(rows), o);
  ASSERT_EQ(g["levels"].size(), 4u);
  auto L = [&](int l) { return g["levels"][l]; };
  EXPECT_TRUE(L(0)["coverage_error_ok"].get<bool>());
  EXPECT_TRUE(L(0)["bias_ok"].get<bool>());
  EXPECT_FALSE(L(0)["ratio_checked"].get<bool>());
  EXPECT_TRUE(L(0)["ratio_ok"].is_null());
  EXPECT_DOUBLE_EQ(L(0)["ratio"].get<double>(), 40.0);
  EXPECT_FALSE(L(1)["coverage_error_ok"].get<bool>());
  EXPECT_TRUE(L(1)["baseline"].is_null());
  EXPECT_FALSE(L(2)["bias_ok"].get<bool>());
  EXPECT_TRUE(L(2)["ratio_checked"].get<bool>());
  EXPECT_EQ(L(2)["baseline"], "sloppy");
  EXPECT_DOUBLE_EQ(L(2)["ratio"].get<double>(), 0.25);
  EXPECT_FALSE(L(2)["ratio_ok"].get<bool>());
  EXPECT_EQ(L(3)["baseline"], "sloppy");
  EXPECT_DOUBLE_EQ(L(3)["ratio"].get<double>(), 0.05);
  EXPECT_TRUE(L(3)["ratio_ok"].get<bool>());
  EXPECT_FALSE(g["all_ok"].get<bool>());

  // Only the passing levels: all met. A level without the primary method is reported and fails.
  std::vector<EvalRow> good = {row(0, "ours", 0.04, 0.01), row(0, "meshopt", 0.5, 0.0), row(3, "ours", 0.01, 0.0),
                               row(3, "sloppy", 0.2, 0.0)};
  EXPECT_TRUE(eval::goalChecks(eval::sortedRows(good), o)["all_ok"].get<bool>());
  good.push_back(row(5, "sloppy", 0.2, 0.0));
  Json g2 = eval::goalChecks(eval::sortedRows(good), o);
  EXPECT_FALSE(g2["all_ok"].get<bool>());
  EXPECT_EQ(g2["levels_without_primary"], Json::array({5}));
  // A goal level without any baseline cannot be checked: not met.
  std::vector<EvalRow> noBase = {row(0, "ours", 0.01, 0.0)};
  EXPECT_FALSE(eval::goalChecks(noBase, o)["all_ok"].get<bool>());
}

TEST(EvalReport, RowsValidateAndSort) {
  std::vector<EvalRow> rows = {row(1, "ours", 0.1, 0), row(0, "ours", 0.2, 0), row(0, "naive", 0.3, 0)};
  auto s = eval::sortedRows(rows);
  EXPECT_EQ(s[0].method, "ours");
  EXPECT_EQ(s[0].level, 0);
  EXPECT_EQ(s[1].method, "naive");
  EXPECT_EQ(s[2].level, 1);
  rows.push_back(row(0, "naive", 0.3, 0));
  EXPECT_THROW(eval::sortedRows(rows), InputError);

  EvalRow r = row(2, "x", 0.5, -0.25, 77.0);
  r.renders = {"a/b.png"};
  r.cameraCoverageError = {0.5};
  EvalRow back = eval::rowFromJson(eval::rowToJson(r), "t");
  EXPECT_EQ(back.level, 2);
  EXPECT_EQ(back.coverageBias, -0.25);
  EXPECT_EQ(*back.bytes, 77.0);
  EXPECT_EQ(back.renders, r.renders);
  Json bad = eval::rowToJson(r);
  bad["coverage_error"] = "0.5";
  EXPECT_THROW(eval::rowFromJson(bad, "t"), InputError);
  bad = eval::rowToJson(r);
  bad.erase("method");
  EXPECT_THROW(eval::rowFromJson(bad, "t"), InputError);
  bad = eval::rowToJson(r);
  bad["renders"] = Json::array({1});
  EXPECT_THROW(eval::rowFromJson(bad, "t"), InputError);
}

TEST(EvalReport, RelativeUrlsAndEscaping) {
  EXPECT_EQ(eval::relativeUrl("out/lod0/a b#1.png", "out"), "lod0/a%20b%231.png");
  EXPECT_EQ(eval::relativeUrl("/x/y/out/lod1/r.png", "/x/y/out/"), "lod1/r.png");
  EXPECT_EQ(eval::relativeUrl("/x/img/r.png", "/x/y/out"), "../../img/r.png");
  EXPECT_EQ(eval::htmlEscape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
  EXPECT_EQ(eval::parseCameraList("all", "cameras"), std::vector<int>{});
  EXPECT_EQ(eval::parseCameraList("0, 8", "cameras"), (std::vector<int>{0, 8}));
  EXPECT_THROW(eval::parseCameraList("0,x", "cameras"), ParamError);
  EXPECT_THROW(eval::parseCameraList("0,,1", "cameras"), ParamError);
}

// The whole report path through the engine: numbers equal CompareRenders' and MeshInfo's, the page
// loads all of its 60 images in Chromium and shows the table; deleting one image is detected.
TEST(EvalReport, GraphRunCsvJsonMatchCompareRendersAndPageLoadsInChromium) {
  SmallRun s;
  s.run();
  const fs::path out = s.t.path / "out";
  const char* methods[2] = {"ours", "meshopt"};

  auto csv = parseCsv(readFile(out / "eval.csv"));
  ASSERT_EQ(csv.size(), 5u);  // header + 2 levels x 2 methods
  Json ej = Json::parse(readFile(out / "eval.json"));
  EXPECT_EQ(ej, s.reportTable);
  ASSERT_EQ(ej["rows"].size(), 4u);
  for (int l = 0; l < 2; ++l)
    for (int m = 0; m < 2; ++m) {
      const auto& c = csv[1 + 2 * l + m];
      const Json& mean = s.cmp[l][m]["mean"];
      const Json& jr = ej["rows"][2 * l + m];
      EXPECT_EQ(c[0], std::to_string(l));
      EXPECT_EQ(c[2], methods[m]);
      EXPECT_EQ(std::strtod(c[1].c_str(), nullptr), 0.04 * std::pow(2.0, l));
      EXPECT_EQ(std::strtod(c[3].c_str(), nullptr), mean["coverage_error"].get<double>());
      EXPECT_EQ(std::strtod(c[4].c_str(), nullptr), mean["coverage_bias"].get<double>());
      EXPECT_EQ(std::strtod(c[5].c_str(), nullptr), mean["color_error"].get<double>());
      EXPECT_EQ(std::strtod(c[6].c_str(), nullptr), s.faces[m]);
      EXPECT_EQ(jr["method"], methods[m]);
      EXPECT_EQ(jr["level"], l);
      EXPECT_EQ(jr["coverage_error"].get<double>(), mean["coverage_error"].get<double>());
      EXPECT_EQ(jr["coverage_bias"].get<double>(), mean["coverage_bias"].get<double>());
      EXPECT_EQ(jr["color_error"].get<double>(), mean["color_error"].get<double>());
      EXPECT_EQ(jr["bytes"].get<double>(), s.faces[m]);
    }
  // The half box really differs from the reference (the metrics are not trivially zero).
  EXPECT_GT(s.cmp[0][1]["mean"]["coverage_error"].get<double>(), 0.05);
  EXPECT_LT(s.cmp[0][1]["mean"]["coverage_bias"].get<double>(), -0.1);

  const std::string html = readFile(out / "report.html");
  EXPECT_NE(html.find("box &lt;test&gt; &amp; co"), std::string::npos);  // escaped title
  EXPECT_EQ(countOf(html, "<img "), 2 * 6 * 5);                             // per level: 6 cameras x (ref + 2 renders + 2 heat maps)
  EXPECT_EQ(countOf(html, "<svg "), 4);                                     // coverage error, bias, colour error, bytes
  EXPECT_EQ(html.find("src=\"/"), std::string::npos);                      // relative URLs only
  EXPECT_NE(html.find("src=\"lod1/diff_meshopt_05.png\""), std::string::npos);

  std::string dom = chromiumDom(out / "report.html");
  EXPECT_NE(dom.find("data-images=\"ok 60\""), std::string::npos) << dom.substr(0, 400);
  std::smatch m;
  std::string tableDom = dom;
  ASSERT_TRUE(std::regex_search(tableDom, m, std::regex("<table[^>]*id=\"eval-table\"[^>]*>([\\s\\S]*?)</table>")));
  EXPECT_EQ(countOf(m[1].str(), "<tr"), 1 + 4);
  EXPECT_EQ(countOf(m[1].str(), "<td"), 4 * 8);  // level, r, method, 3 metrics, bytes, bytes ratio

  // A missing image is detected (and shown in a banner naming it).
  fs::remove(out / "lod1" / "diff_meshopt_03.png");
  dom = chromiumDom(out / "report.html");
  EXPECT_EQ(dom.find("data-images=\"ok"), std::string::npos);
  EXPECT_NE(dom.find("data-images=\"missing 1 of 60\""), std::string::npos);
  EXPECT_NE(dom.find("failed to load: lod1/diff_meshopt_03.png"), std::string::npos);

  // A page without its table is told apart: the regex check above fails on it.
  std::string noTable = std::regex_replace(dom, std::regex("id=\"eval-table\""), "id=\"x\"");
  EXPECT_FALSE(std::regex_search(noTable, m, std::regex("<table[^>]*id=\"eval-table\"")));
}

TEST(EvalReport, DeterministicAndBadBytesPointerNamed) {
  SmallRun a, b;
  a.run();
  b.run();
  // Same inputs -> same report bytes (the report embeds no time or absolute path).
  for (const char* f : {"report.html", "eval.csv", "eval.json"})
    EXPECT_EQ(readFile(a.t.path / "out" / f), readFile(b.t.path / "out" / f)) << f;
  SmallRun c;
  try {
    c.run({{"bad_pointer", "/no_such_count"}});
    FAIL() << "a bytes pointer naming nothing must fail";
  } catch (const Error& e) {
    EXPECT_NE(e.located().find("/no_such_count"), std::string::npos) << e.located();
    EXPECT_NE(e.located().find("row_b"), std::string::npos) << e.located();
  }
  // Renders of other cameras than the metrics (10 orbit PNGs for 6 compared axis views): refused, named.
  SmallRun d;
  try {
    d.run({{"b_renders", "render_orbit.files"}});
    FAIL() << "renders that do not match the compared cameras must fail";
  } catch (const Error& e) {
    EXPECT_NE(e.located().find("input 'renders' has 10 PNG(s) but 'compare' has 6 camera(s)"), std::string::npos) << e.located();
  }
}

// `lodgraph eval` end to end on the built-in tree with the embedded evaluation graph.
TEST(EvalReport, CliEvalBuiltInTreeEndToEnd) {
  TempDir t;
  const std::string cmd = std::string(LODGRAPH_CLI) + " eval -o " + t.str() +
                          " --levels 2 --voxels 16 --no-cache -q --set spp=1 --set views=axes --set rays=16 "
                          "--set attribute_hits=4 2> " + (t / "err.txt");
  int rc = std::system(cmd.c_str());
  ASSERT_EQ(rc, 0) << cmd << "\n" << readFile(t / "err.txt");
  const fs::path out = t.path;
  for (const char* f : {"report.html", "eval.csv", "eval.json"}) EXPECT_TRUE(fs::exists(out / f)) << f;
  auto csv = parseCsv(readFile(out / "eval.csv"));
  ASSERT_EQ(csv.size(), 1u + 2 * 5);  // 2 levels x (ours, meshopt, sloppy, volume, naive)
  std::set<std::string> methods;
  for (size_t i = 1; i < csv.size(); ++i) {
    methods.insert(csv[i][2]);
    const double ce = std::strtod(csv[i][3].c_str(), nullptr);
    EXPECT_TRUE(ce >= 0 && ce <= 1) << csv[i][3];
    EXPECT_FALSE(csv[i][6].empty()) << "bytes of " << csv[i][2];
  }
  EXPECT_EQ(methods, (std::set<std::string>{"ours", "meshopt", "sloppy", "volume", "naive"}));
  std::string dom = chromiumDom(out / "report.html");
  EXPECT_NE(dom.find("data-images=\"ok "), std::string::npos) << dom.substr(0, 400);
  EXPECT_NE(dom.find("id=\"eval-table\""), std::string::npos);
}
