// EvalReportRow node: one row of the evaluation of Loubet & Neyret 2017, Fig. 12 (image-space
// occlusion error of a LoD against the reference), folded per level and method.
#include "eval/EvalReportRow.hpp"

#include <filesystem>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

namespace {

// The PNG paths of a FileSet, in order (Render writes <path>_<kk>.exr and .png per camera,
// CompareRenders <path>_<kk>.png).
std::vector<std::string> pngPaths(const FileSet* f) {
  std::vector<std::string> out;
  if (!f) return out;
  for (auto& file : f->files) {
    std::string ext = std::filesystem::path(file.path).extension().string();
    for (auto& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
    if (ext == ".png") out.push_back(file.path);
  }
  return out;
}

double metric(const Json& t, const char* key) {
  if (!t.is_object() || !t.contains("mean") || !t["mean"].is_object() || !t["mean"].contains(key) ||
      !t["mean"][key].is_number())
    throw InputError(std::string("input 'compare' has no numeric mean.") + key + " (connect CompareRenders.table)");
  return t["mean"][key].get<double>();
}

}  // namespace

NodeType makeEvalReportRowNodeType() {
  NodeType t;
  t.name = "EvalReportRow";
  t.version = 1;
  t.category = "eval";
  t.doc =
      "Appends one row (level, method) to the evaluation rows folded along the LoD repeat block (a carry, like "
      "ManifestLevel): the CompareRenders averages over cameras (coverage_error, coverage_bias, color_error; "
      "Loubet & Neyret 2017, Fig. 12 image-space occlusion error), the per-camera coverage errors, the method's "
      "compact byte size read from a table by JSON pointer, and the PNG paths of its renders, its coverage-difference "
      "heat maps and the level's reference renders (for EvalReport's image grid). A duplicate (level, method) or a "
      "camera-count mismatch between the images and the metrics is an input error.";
  t.inputs = {
      {"previous", "Table", "Rows so far (EvalReportRow.rows), or any other table (e.g. ReadMesh.stats) to start a new "
                            "list. Optional: unconnected starts a new list.", true},
      {"compare", "Table", "CompareRenders.table of this method against the reference at this level."},
      {"renders", "Files", "Render.files of this method (its PNGs are shown). Optional.", true},
      {"heatmaps", "Files", "CompareRenders.files (coverage-difference heat maps). Optional.", true},
      {"reference", "Files", "Render.files of the reference at this level. Optional.", true},
      {"bytes", "Table", "A table holding this method's compact byte size at `bytes_pointer` (e.g. ManifestLevel's "
                         "manifest, MeshoptSimplify.stats). Optional: unconnected = bytes unknown.", true},
  };
  t.outputs = {{"rows", "Table", "{eval_rows: [...]}: the rows so far with this one appended."}};
  t.params = {
      stringParam("method", nullptr, "Method name shown in the report and the CSV (required, e.g. ours, meshopt)."),
      intParam("level", nullptr, 0, 64, "", "Level index k (required)."),
      floatParam("resolution", nullptr, 0.0, std::numeric_limits<double>::infinity(), "world units",
                 "r_k of this level (required, > 0).", true),
      stringParam("bytes_pointer", "/compact_bytes",
                  "JSON pointer (RFC 6901) into the `bytes` table naming the compact byte count, e.g. "
                  "/levels/2/compact_bytes in a manifest. Default /compact_bytes."),
  };
  t.validate = [](const Json& p) {
    if (p.at("method").get<std::string>().empty()) throw ParamError("method", "must not be empty");
    try {
      (void)Json::json_pointer(p.at("bytes_pointer").get<std::string>());
    } catch (const std::exception& e) {
      throw ParamError("bytes_pointer", "'" + p.at("bytes_pointer").get<std::string>() + "' is not a JSON pointer (e.g. /compact_bytes)");
    }
  };
  t.compute = [](ComputeContext& c) {
    auto prev = c.input<Table>("previous");
    auto cmp = c.requireInput<Table>("compare");
    auto renders = c.input<FileSet>("renders");
    auto heat = c.input<FileSet>("heatmaps");
    auto ref = c.input<FileSet>("reference");
    auto bytes = c.input<Table>("bytes");

    eval::EvalRow r;
    r.method = c.getString("method");
    r.level = int(c.getInt("level"));
    r.resolution = c.getFloat("resolution");
    r.coverageError = metric(cmp->data, "coverage_error");
    r.coverageBias = metric(cmp->data, "coverage_bias");
    r.colorError = metric(cmp->data, "color_error");
    if (cmp->data.contains("cameras") && cmp->data["cameras"].is_array())
      for (auto& cam : cmp->data["cameras"]) {
        if (!cam.is_object() || !cam.contains("coverage_error") || !cam["coverage_error"].is_number())
          throw InputError("input 'compare': cameras[] entries need a numeric coverage_error (connect CompareRenders.table)");
        r.cameraCoverageError.push_back(cam["coverage_error"].get<double>());
      }
    r.renders = pngPaths(renders.get());
    r.heatmaps = pngPaths(heat.get());
    r.reference = pngPaths(ref.get());
    const size_t ncam = r.cameraCoverageError.size();
    auto checkCount = [&](const std::vector<std::string>& v, const char* port) {
      if (!v.empty() && v.size() != ncam)
        throw InputError("input '" + std::string(port) + "' has " + std::to_string(v.size()) + " PNG(s) but 'compare' has " +
                         std::to_string(ncam) + " camera(s) (method " + r.method + ", level " + std::to_string(r.level) + ")");
    };
    checkCount(r.renders, "renders");
    checkCount(r.heatmaps, "heatmaps");
    checkCount(r.reference, "reference");
    if (bytes) {
      const std::string ptr = c.getString("bytes_pointer");
      Json::json_pointer jp(ptr);
      if (!bytes->data.contains(jp) || !bytes->data.at(jp).is_number() || bytes->data.at(jp).get<double>() < 0)
        throw InputError("input 'bytes' has no non-negative number at " + ptr + " (see param bytes_pointer)");
      r.bytes = bytes->data.at(jp).get<double>();
    }

    auto out = std::make_shared<Table>();
    out->data["eval_rows"] = Json::array();
    if (prev && prev->data.is_object() && prev->data.contains("eval_rows")) {
      const Json& rows = prev->data["eval_rows"];
      if (!rows.is_array()) throw InputError("input 'previous': eval_rows must be an array (connect EvalReportRow.rows)");
      for (size_t i = 0; i < rows.size(); ++i) {
        eval::EvalRow p = eval::rowFromJson(rows[i], "previous/eval_rows/" + std::to_string(i));
        if (p.level == r.level && p.method == r.method)
          throw InputError("level " + std::to_string(r.level) + " already has a row for method '" + r.method + "'");
      }
      out->data["eval_rows"] = rows;
    }
    out->data["eval_rows"].push_back(eval::rowToJson(r));
    c.output<Table>("rows", std::shared_ptr<const Table>(out));
  };
  return t;
}

static const bool kRegistered = registerNode(makeEvalReportRowNodeType());

}  // namespace lodgraph
