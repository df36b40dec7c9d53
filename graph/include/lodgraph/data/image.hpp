// Image: a float image on a port (previews, renders, coverage passes), channels interleaved.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<std::string> channelNames;  // e.g. {"R","G","B","A"}
  std::vector<float> pixels;              // width*height*channels, row-major, top row first
  std::string colorSpace;                 // e.g. "lin_rec709"
  float& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

void serializeImage(const Image& im, ByteWriter& w);
std::shared_ptr<const Image> deserializeImage(ByteReader& r);

LODGRAPH_VALUE_TYPE(Image, "Image");

}  // namespace lodgraph
