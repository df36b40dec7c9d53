// Colour management for texture baking (OpenColorIO 2.1).
//
// Loubet & Neyret 2017 (Sec. 4.2) pre-filter albedos linearly, which is only meaningful on linear
// (scene-referred) values: texels are converted to the config's scene_linear space before any
// filtering or averaging.
//
// Config choice: the node's param (a file) > $OCIO > a built-in default that lodgraph builds
// itself (lin_rec709 = scene_linear, srgb_tx = texture_paint, raw = data). `ocio://` URIs are
// refused (built-in configs need OCIO 2.2).
//
// A texture's colour space: explicit param (must exist in the config) > the asset's hint (e.g. glTF
// baseColor = sRGB, used when the config knows the name or alias) > the config's file rules
// (unless only the Default rule matches) > the `texture_paint` role for 8/16-bit integer
// images, `scene_linear` for float (half/float/double) images. Data textures (roughness, alpha,
// normal maps) are never converted.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include <OpenColorIO/OpenColorIO.h>

namespace lodgraph::color {

namespace OCIO = OCIO_NAMESPACE;

struct ColorConfig {
  OCIO::ConstConfigRcPtr config;
  std::string source;       // "param <path>", "$OCIO <path>" or "built-in"
  std::string cacheId;      // OCIO's cache id (changes when the config's content changes)
  std::string sceneLinear;  // name of the colour space the scene_linear role points to
};

// The YAML of the built-in default config.
const std::string& builtinConfigYaml();
// paramPath: the node's config param ("" = not set). Throws InputError (bad file, ocio:// URI,
// no scene_linear role) naming the file.
std::shared_ptr<const ColorConfig> loadColorConfig(const std::string& paramPath);

enum class TextureKind { Color, Data };

struct SpaceChoice {
  std::string space;   // colour space name in the config ("" for data: no conversion)
  std::string reason;  // "param", "asset", "file rule '<name>'", "role texture_paint", "role scene_linear", "data"
  bool isData() const { return space.empty(); }
};

// isFloatImage: the file stores half/float/double values. warnings receive non-fatal notes.
// Throws ParamError(paramName) when explicitSpace is not in the config.
SpaceChoice chooseTextureSpace(const ColorConfig& cfg, const std::string& path, TextureKind kind,
                               bool isFloatImage, const std::string& explicitSpace,
                               const std::string& assetHint, std::vector<std::string>& warnings,
                               const std::string& paramName = "colorspace");

// Converts interleaved pixels in place from `space` to the config's scene_linear; the first 3
// channels are colour (nchannels 3 or 4; a 4th channel passes through unchanged).
void convertToSceneLinear(const ColorConfig& cfg, const std::string& space, float* pixels, size_t npixels,
                          int nchannels);

}  // namespace lodgraph::color
