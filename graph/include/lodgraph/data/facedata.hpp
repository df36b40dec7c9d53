// FaceData: named per-face float arrays aligned with a mesh's faces (e.g. "coverage" from baking).
// Splitting such data onto its own port lets the engine's early cutoff skip consumers that only
// need it (a colour-only texture edit re-bakes albedo but leaves coverage, and hence the
// voxelizer's ray casting, cached).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct FaceData {
  std::string name;       // e.g. "coverage"
  int components = 1;     // values per face
  std::vector<float> values;  // faceCount * components
  size_t faceCount() const { return components ? values.size() / components : 0; }
  float at(size_t face, int c = 0) const { return values[face * components + c]; }
};

void serializeFaceData(const FaceData& d, ByteWriter& w);
std::shared_ptr<const FaceData> deserializeFaceData(ByteReader& r);

LODGRAPH_VALUE_TYPE(FaceData, "FaceData");

}  // namespace lodgraph
