// Render image encoding (issue 8; paper Fig. 12 style figures). See render_io.hpp.
#include "render/render_io.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "lodgraph/error.hpp"

namespace lodgraph::render {

namespace {

// Writes through an in-memory proxy when the format supports it, else through a temp file read back.
std::string writeImageBytes(const char* format, const OIIO::ImageSpec& spec, OIIO::TypeDesc type, const void* data) {
  auto out = OIIO::ImageOutput::create(format);
  if (!out) throw ComputeError(std::string("OIIO has no ") + format + " writer");
  const std::string name = std::string("render.") + format;
  if (out->supports("ioproxy")) {
    std::vector<unsigned char> buf;
    OIIO::Filesystem::IOVecOutput proxy(buf);
    if (out->set_ioproxy(&proxy) && out->open(name, spec)) {
      if (!out->write_image(type, data)) throw ComputeError(std::string(format) + " encode failed: " + out->geterror());
      out->close();
      return std::string(buf.begin(), buf.end());
    }
    out = OIIO::ImageOutput::create(format);
  }
  namespace fs = std::filesystem;
  const fs::path tmp = fs::temp_directory_path() /
                       ("lodgraph_render_" + std::to_string(std::hash<std::thread::id>()(std::this_thread::get_id())) +
                        "_" + std::to_string(reinterpret_cast<uintptr_t>(data)) + "." + format);
  if (!out->open(tmp.string(), spec) || !out->write_image(type, data))
    throw ComputeError(std::string(format) + " encode failed: " + out->geterror(), tmp.string());
  out->close();
  std::ifstream in(tmp, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  std::error_code ec;
  fs::remove(tmp, ec);
  return ss.str();
}

}  // namespace

std::string encodeExr(const Image& im) {
  if (im.width <= 0 || im.height <= 0 || im.channels <= 0 || im.pixels.size() != size_t(im.width) * im.height * im.channels)
    throw ComputeError("encodeExr: invalid image");
  OIIO::ImageSpec spec(im.width, im.height, im.channels, OIIO::TypeDesc::FLOAT);
  if (int(im.channelNames.size()) == im.channels) spec.channelnames = im.channelNames;
  spec.alpha_channel = -1;
  for (int c = 0; c < im.channels; ++c)
    if (spec.channelnames[c] == "A") spec.alpha_channel = c;
  spec.attribute("compression", "zip");
  if (!im.colorSpace.empty()) spec.attribute("oiio:ColorSpace", im.colorSpace);
  spec.attribute("DateTime", "");  // no timestamps: same pixels → same bytes
  spec.attribute("Software", "lodgraph");
  return writeImageBytes("exr", spec, OIIO::TypeDesc::FLOAT, im.pixels.data());
}

std::string encodeDisplayPng(const Image& im, const DisplayOptions& opt) {
  if (im.width <= 0 || im.height <= 0 || im.channels < 3 || im.pixels.size() != size_t(im.width) * im.height * im.channels)
    throw ComputeError("encodeDisplayPng: invalid image");
  const size_t np = size_t(im.width) * im.height;
  std::vector<float> rgb(np * 3);
  for (size_t i = 0; i < np; ++i) {
    const float* p = &im.pixels[i * im.channels];
    const float a = im.channels >= 4 ? std::clamp(p[3], 0.f, 1.f) : 1.f;
    for (int c = 0; c < 3; ++c) {
      float v = p[c] + (1.f - a) * opt.background[c];
      rgb[i * 3 + c] = std::isfinite(v) ? v : 0.f;
    }
  }
  if (opt.config) {
    const auto& cfg = *opt.config->config;
    std::string src = im.colorSpace.empty() ? opt.config->sceneLinear : im.colorSpace;
    if (!cfg.getColorSpace(src.c_str()))
      throw InputError("image colour space '" + src + "' is not in the OCIO config (" + opt.config->source + ")");
    std::string display = opt.display.empty() ? cfg.getDefaultDisplay() : opt.display;
    if (display.empty()) throw ParamError("display", "the OCIO config defines no display");
    bool found = false;
    for (int i = 0; i < cfg.getNumDisplays(); ++i)
      if (display == cfg.getDisplay(i)) found = true;
    if (!found) throw ParamError("display", "display '" + display + "' is not in the OCIO config");
    std::string view = opt.view.empty() ? cfg.getDefaultView(display.c_str()) : opt.view;
    found = false;
    for (int i = 0; i < cfg.getNumViews(display.c_str()); ++i)
      if (view == cfg.getView(display.c_str(), i)) found = true;
    if (!found) throw ParamError("view", "view '" + view + "' is not a view of display '" + display + "'");
    try {
      auto proc = opt.config->config->getProcessor(src.c_str(), display.c_str(), view.c_str(),
                                                   color::OCIO::TRANSFORM_DIR_FORWARD);
      auto cpu = proc->getDefaultCPUProcessor();
      color::OCIO::PackedImageDesc desc(rgb.data(), long(im.width), long(im.height), 3);
      cpu->apply(desc);
    } catch (const color::OCIO::Exception& e) {
      throw ComputeError(std::string("OCIO display transform failed: ") + e.what());
    }
  } else {
    for (float& v : rgb) {
      v = std::clamp(v, 0.f, 1.f);
      v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
    }
  }
  std::vector<unsigned char> px(np * 3);
  for (size_t i = 0; i < px.size(); ++i) {
    float v = std::isfinite(rgb[i]) ? std::clamp(rgb[i], 0.f, 1.f) : 0.f;
    px[i] = static_cast<unsigned char>(std::lround(v * 255.f));
  }
  OIIO::ImageSpec spec(im.width, im.height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("png:compressionLevel", 6);
  return writeImageBytes("png", spec, OIIO::TypeDesc::UINT8, px.data());
}

Image decodeImage(const std::string& bytes, const std::string& extension) {
  OIIO::Filesystem::IOMemReader mem(bytes.data(), bytes.size());
  auto in = OIIO::ImageInput::create(extension);
  if (!in) throw InputError("cannot decode image: no reader for ." + extension);
  OIIO::ImageSpec s0;
  if (!in->set_ioproxy(&mem) || !in->open("mem." + extension, s0))
    throw InputError("cannot decode image: " + in->geterror());
  const OIIO::ImageSpec& s = in->spec();
  Image im;
  im.width = s.width;
  im.height = s.height;
  im.channels = s.nchannels;
  im.channelNames = s.channelnames;
  im.pixels.resize(size_t(s.width) * s.height * s.nchannels);
  if (!in->read_image(0, 0, 0, s.nchannels, OIIO::TypeDesc::FLOAT, im.pixels.data()))
    throw InputError("cannot decode image: " + in->geterror());
  in->close();
  return im;
}

}  // namespace lodgraph::render
