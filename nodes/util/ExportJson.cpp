#include "util/ExportJson.hpp"

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"

namespace lodgraph {

NodeType makeExportJsonNodeType() {
  NodeType t;
  t.name = "ExportJson";
  t.version = 1;
  t.category = "export";
  t.doc = "Writes a Table as a JSON file (2-space indent, keys sorted, trailing newline).";
  t.inputs = {{"table", "Table", "the data to write"}};
  t.outputs = {{"files", "Files", "the JSON file"}};
  t.params = {pathParam("path", nullptr, "destination file (e.g. ${out}/stats.json)")};
  t.compute = [](ComputeContext& c) {
    auto tab = c.requireInput<Table>("table");
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({c.getString("path"), tab->data.dump(2) + "\n"});
    c.output("files", std::shared_ptr<const FileSet>(fs));
  };
  return t;
}

static const bool kRegistered = registerNode(makeExportJsonNodeType());

}  // namespace lodgraph
