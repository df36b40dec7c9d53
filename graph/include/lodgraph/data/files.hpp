// FileSet: the bytes of output files a node produces. Export nodes do not write to disk
// themselves: they return a FileSet, the engine caches it like any value and, once the whole run
// succeeded, writes each file atomically (temp file in the same directory, then rename). A file whose
// bytes on disk already match is left untouched. So an interrupted or failed run writes nothing
// half-finished, and a cached re-run produces byte-identical outputs.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct OutputFile {
  std::string path;   // destination path (absolute, or relative to the working directory)
  std::string bytes;  // full contents
};

struct FileSet {
  std::vector<OutputFile> files;
};

void serializeFileSet(const FileSet& f, ByteWriter& w);
std::shared_ptr<const FileSet> deserializeFileSet(ByteReader& r);

// Writes `bytes` to `path` atomically (creates parent directories). Returns false if the file
// already held exactly these bytes (nothing written). Throws OutputError naming the file.
bool writeFileAtomic(const std::string& path, const std::string& bytes);

LODGRAPH_VALUE_TYPE(FileSet, "Files");

}  // namespace lodgraph
