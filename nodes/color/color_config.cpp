// Colour management for baking (OpenColorIO 2.1). Loubet & Neyret 2017 Sec. 4.2: albedos are
// pre-filtered linearly, so texels are converted to scene_linear first. Policy in color_config.hpp.
#include "color/color_config.hpp"

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "lodgraph/error.hpp"

namespace lodgraph::color {

const std::string& builtinConfigYaml() {
  // sRGB decode: ExponentWithLinearTransform (forward = encoded → linear) with the IEC 61966-2-1
  // parameters gamma 2.4, offset 0.055.
  static const std::string yaml = R"(ocio_profile_version: 2.1

name: lodgraph-default
description: lodgraph built-in default config (linear Rec.709 working space, sRGB textures, raw data)

roles:
  color_picking: srgb_tx
  data: raw
  default: raw
  scene_linear: lin_rec709
  texture_paint: srgb_tx

file_rules:
  - !<Rule> {name: Default, colorspace: default}

displays:
  sRGB:
    - !<View> {name: Raw, colorspace: raw}

active_displays: []
active_views: []

colorspaces:
  - !<ColorSpace>
    name: lin_rec709
    aliases: [Linear Rec.709 (sRGB), lin_srgb]
    family: Linear
    encoding: scene-linear
    isdata: false
    description: Scene-linear Rec.709 primaries, D65 white (the reference space)

  - !<ColorSpace>
    name: srgb_tx
    aliases: [sRGB - Texture, srgb_texture, sRGB]
    family: Texture
    encoding: sdr-video
    isdata: false
    description: sRGB-encoded Rec.709 texture
    to_scene_reference: !<ExponentWithLinearTransform> {gamma: 2.4, offset: 0.055}

  - !<ColorSpace>
    name: raw
    aliases: [Raw, Utility - Raw]
    family: Data
    encoding: data
    isdata: true
    description: Non-colour data, never converted
)";
  return yaml;
}

namespace {
std::shared_ptr<ColorConfig> finish(OCIO::ConstConfigRcPtr c, std::string source, const std::string& where) {
  auto cfg = std::make_shared<ColorConfig>();
  cfg->config = c;
  cfg->source = std::move(source);
  cfg->cacheId = c->getCacheID();
  auto sl = c->getColorSpace(OCIO::ROLE_SCENE_LINEAR);
  if (!sl) throw InputError("OCIO config has no scene_linear role", where);
  cfg->sceneLinear = sl->getName();
  return cfg;
}

std::shared_ptr<const ColorConfig> fromFile(const std::string& path, const std::string& source) {
  if (path.rfind("ocio://", 0) == 0)
    throw InputError("built-in OCIO config URIs (" + path + ") need OpenColorIO 2.2; this build has " +
                         OCIO::GetVersion() + ": give a config file path instead",
                     source);
  if (!std::filesystem::exists(path)) throw InputError("OCIO config file not found", path);
  try {
    return finish(OCIO::Config::CreateFromFile(path.c_str()), source + " " + path, path);
  } catch (const OCIO::Exception& e) {
    std::string m = e.what();
    for (char& ch : m)
      if (ch == '\n') ch = ' ';
    throw InputError("cannot load OCIO config: " + m, path);
  }
}
}  // namespace

std::shared_ptr<const ColorConfig> loadColorConfig(const std::string& paramPath) {
  if (!paramPath.empty()) return fromFile(paramPath, "param");
  if (const char* env = std::getenv("OCIO"); env && *env) return fromFile(env, "$OCIO");
  static const std::shared_ptr<const ColorConfig> builtin = [] {
    std::istringstream in(builtinConfigYaml());
    return std::shared_ptr<const ColorConfig>(finish(OCIO::Config::CreateFromStream(in), "built-in", "built-in config"));
  }();
  return builtin;
}

SpaceChoice chooseTextureSpace(const ColorConfig& cfg, const std::string& path, TextureKind kind,
                               bool isFloatImage, const std::string& explicitSpace,
                               const std::string& assetHint, std::vector<std::string>& warnings,
                               const std::string& paramName) {
  if (kind == TextureKind::Data) return {"", "data"};
  const auto& c = cfg.config;
  auto resolved = [&](const std::string& name) -> std::string {
    auto cs = c->getColorSpace(name.c_str());
    return cs ? cs->getName() : std::string();
  };
  auto dataCheck = [&](SpaceChoice s) {
    auto cs = c->getColorSpace(s.space.c_str());
    if (cs && cs->isData()) return SpaceChoice{"", s.reason + " (data)"};
    return s;
  };
  if (!explicitSpace.empty()) {
    std::string n = resolved(explicitSpace);
    if (n.empty()) throw ParamError(paramName, "colour space '" + explicitSpace + "' is not in the OCIO config (" + cfg.source + ")");
    return dataCheck({n, "param"});
  }
  if (!assetHint.empty()) {
    std::string n = resolved(assetHint);
    if (!n.empty()) return dataCheck({n, "asset"});
    warnings.push_back(path + ": the asset's colour space '" + assetHint + "' is not in the OCIO config; using the config's rules");
  }
  if (!c->filepathOnlyMatchesDefaultRule(path.c_str())) {
    size_t rule = 0;
    const char* n = c->getColorSpaceFromFilepath(path.c_str(), rule);
    if (n && *n) {
      std::string r = resolved(n);
      if (!r.empty()) return dataCheck({r, std::string("file rule '") + c->getFileRules()->getName(rule) + "'"});
    }
  }
  if (isFloatImage) return {cfg.sceneLinear, "role scene_linear"};
  std::string tp = resolved(OCIO::ROLE_TEXTURE_PAINT);
  if (tp.empty()) {
    warnings.push_back(path + ": the OCIO config has no texture_paint role; the 8/16-bit texture is read as scene_linear");
    return {cfg.sceneLinear, "role scene_linear (no texture_paint role)"};
  }
  return dataCheck({tp, "role texture_paint"});
}

void convertToSceneLinear(const ColorConfig& cfg, const std::string& space, float* pixels, size_t npixels,
                          int nchannels) {
  if (space.empty() || npixels == 0) return;
  if (nchannels != 3 && nchannels != 4) throw ComputeError("convertToSceneLinear: 3 or 4 channels expected");
  try {
    auto proc = cfg.config->getProcessor(space.c_str(), cfg.sceneLinear.c_str());
    auto cpu = proc->getDefaultCPUProcessor();
    // Process in rows of at most 1<<20 pixels (PackedImageDesc takes a width and height).
    const size_t chunk = size_t(1) << 20;
    for (size_t off = 0; off < npixels; off += chunk) {
      const size_t n = std::min(chunk, npixels - off);
      OCIO::PackedImageDesc desc(pixels + off * nchannels, long(n), 1, nchannels);
      cpu->apply(desc);
    }
  } catch (const OCIO::Exception& e) {
    throw ComputeError(std::string("OCIO conversion from '") + space + "' to '" + cfg.sceneLinear + "' failed: " + e.what());
  }
}

}  // namespace lodgraph::color
