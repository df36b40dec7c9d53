// Encoding render images (issue 8, paper Fig. 12 figures): linear EXR (float RGBA, premultiplied)
// and display PNG (8-bit, composited over a background) through OIIO in memory. The PNG's
// display encoding is OCIO's display/view transform from the image's working space when a config
// is given, else the plain sRGB OETF.
#pragma once
#include <array>
#include <memory>
#include <string>

#include "color/color_config.hpp"
#include "lodgraph/data/image.hpp"

namespace lodgraph::render {

// Float EXR of an image (all channels, names from channelNames), bytes in memory.
std::string encodeExr(const Image& im);

struct DisplayOptions {
  std::shared_ptr<const color::ColorConfig> config;  // null: plain sRGB OETF
  std::string display, view;                         // empty: the config's defaults
  std::array<float, 3> background{1.f, 1.f, 1.f};    // linear, composited under premultiplied RGBA
};

// 8-bit RGB PNG: premultiplied RGBA composited over the background, then display-encoded.
// Throws InputError when the image's colour space is not in the config, ParamError on a bad
// display/view.
std::string encodeDisplayPng(const Image& rgba, const DisplayOptions& opt);

// Decodes an image file held in memory (EXR/PNG) into floats (for round-trip checks).
Image decodeImage(const std::string& bytes, const std::string& extension);

}  // namespace lodgraph::render
