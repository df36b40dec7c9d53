// ExportVdb node: writes the sparse voxel grids of paper Sec. 5 / 6.3 as one .vdb per LoD (returns the
// bytes as a FileSet; the engine writes them atomically).
#include "voxel/ExportVdb.hpp"

#include <cctype>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph {

NodeType makeExportVdbNodeType() {
  NodeType t;
  t.name = "ExportVdb";
  t.version = 1;
  t.category = "export";
  t.doc = "Writes a Volume's grids and metadata as an OpenVDB (.vdb) file (paper Sec. 5 volume data).";
  t.inputs = {{"volume", "Volume", "Grids to write.", false}};
  t.outputs = {{"files", "Files", "The .vdb file (path + bytes)."}};
  t.params = {pathParam("path", nullptr, "Output .vdb path (relative to the working directory). Required.")};
  t.compute = [](ComputeContext& ctx) {
    auto vol = ctx.requireInput<Volume>("volume");
    std::string path = ctx.getString("path");
    if (path.empty()) throw ParamError("path", "must not be empty");
    auto fs = std::make_shared<FileSet>();
    fs->files.push_back({path, volumeToVdbBytes(*vol)  /* deterministic: content-derived archive UUID */});
    ctx.output<FileSet>("files", std::shared_ptr<const FileSet>(std::move(fs)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeExportVdbNodeType());

}  // namespace lodgraph
