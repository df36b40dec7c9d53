// Per-triangle attribute baking (Loubet & Neyret 2017, Sec. 4.2: "per-triangle attributes can be
// retrieved with texture sampling. GGX roughness directly translates to the SGGX representation").
//
// For each triangle, the area-average of each texture over its UV footprint: the triangle is split
// into n² congruent sub-triangles (n per edge); each is one sample at its centroid, looked up with
// OIIO's TextureSystem with the sub-triangle's UV edge vectors as filter derivatives (so the
// footprint matches the sample spacing and MIP-mapping integrates what the lattice skips). The
// sample count N = n² adapts to the footprint: N ≈ samples_per_texel · (footprint in texels of the
// material's largest texture), clamped to [min_samples, max_samples]. Wrap: periodic (UVs outside
// [0,1] repeat). Bilinear interpolation within MIP levels.
//
// Exact colour means: when every sample of a material has the same weight (no alpha map, no diffuse or
// specular texture with alpha, so w_s = w below), the colour part needs no samples: albedo and specular are
// Kd · and Ks · the exact area mean over the UV triangle of the texture's bilinear interpolant at level 0
// (periodic), computed by clipping the triangle against the bilinear cells (between texel centres): cells
// inside the triangle from per-row prefix sums of cell integrals, boundary pieces from their exact moments
// (1, x, y, xy). This is the value the sampled estimate converges to; cost O(footprint perimeter) per face.
// The SGGX part (roughness / normal-map lookups) stays sampled. Faces whose footprint spans more than 65536
// texels along u or v (or with |u|, |v| >= 1e5 or non-finite UVs) keep the sampled colour path.
//
// Colour: colour textures (diffuse, specular) are converted to the OCIO config's scene_linear space
// per texel (color/color_config.hpp) and alpha-premultiplied before MIP-mapping, so filtering and
// averaging happen on linear, premultiplied values; roughness, alpha and normal maps are data.
// Prepared textures are cached as tiled, uncompressed MIP-mapped float EXRs, content-addressed by
// (texture bytes, colour space, config cache id), under $TMPDIR/lodgraph-texcache/.
//
// Per face (weights w_s: alpha α_s·opacity for blended materials, step(α_s·opacity ≥ cutoff) for
// alpha-tested ones, 1 without an alpha source; alpha from map_d / the diffuse texture's alpha):
//   coverage = Σ w_s / N
//   albedo   = Kd · Σ w_s c_s / Σ w_s   (c_s the unpremultiplied linear texel colour; plain mean if Σw = 0)
//   specular = Ks · Σ w_s s_s / Σ w_s
//   SGGX     = Σ w_s S(n_s, α_s) / Σ w_s + ε I,   S(n, α) = n nᵀ + α² (I − n nᵀ)
// where α_s = Material::roughness without a roughness map, else (Material::roughness · r_s)² with
// r_s the map's perceptual roughness (G channel for ≥3-channel maps, else channel 0), and n_s the
// face normal perturbed by the tangent-space normal map (tangent frame from the UV gradients,
// OpenGL convention: green = +v), which pre-filters normal detail into the SGGX (linear SGGX
// mixing, Heitz et al. 2015). S is linear in n nᵀ, so normal maps are prepared as the 6 second
// moments of each texel's unit tangent-space normal: a MIP-filtered lookup gives E[v vᵀ] over the
// sample's footprint exactly, S_s = (1 − α_s²) M E[v vᵀ] Mᵀ + α_s² I (M = [T B n]), and the normal
// spread inside a footprint is kept at any sample count. Faces without a material use the Material defaults.
//
// Missing texture: MissingTexture::Error → InputError naming the file and the material;
// MissingTexture::Constant → a warning, and the texture is treated as absent (constant 1 for
// colour/alpha/roughness maps, i.e. the material's factor alone; no normal perturbation).
//
// Items (per-item caching, Gaffer-style): faces are baked in blocks of one material (face order, up to
// 16384 faces each). With an ItemCache, each block's values are looked up under a key hashing the bake
// options, the colour config, the material's definition, the content of every texture it reads and its
// faces' positions and UVs; so an edit of one texture re-bakes only the faces of materials reading it.
// Each block is two items: colour (albedo, specular, coverage: diffuse, specular and alpha maps) and SGGX
// (roughness, normal and alpha maps, plus the diffuse map when it is the alpha source), so a colour-texture
// edit re-runs only the colour lookups (not the normal-map ones). Both parts are independent sums over the
// same samples: computed together or apart, the values are the same bytes.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "color/color_config.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/hash.hpp"
#include "lodgraph/interrupter.hpp"

namespace lodgraph::bake {

enum class MissingTexture { Error, Constant };

struct BakeOptions {
  int minSamples = 1;             // per triangle
  int maxSamples = 256;           // per triangle (MIP filtering integrates the rest of a footprint)
  double samplesPerTexel = 1.0;   // samples per texel of footprint (level 0)
  double sggxEpsilon = 1e-4;      // ε of the ε·I added to keep S invertible
  std::string albedoColorSpace;   // explicit colour space of diffuse maps ("" = rules)
  std::string specularColorSpace; // explicit colour space of specular maps ("" = rules)
  MissingTexture missing = MissingTexture::Error;
};

struct TextureReport {
  std::string path, material, slot, colorSpace, reason;
  int width = 0, height = 0, channels = 0;
  bool missing = false;
};

struct BakeResult {
  Mesh mesh;
  std::vector<float> coverage;  // per face
  std::vector<TextureReport> textures;
  std::vector<std::string> warnings;
  uint64_t samples = 0;         // sub-triangle samples taken
  size_t texturedFaces = 0;
  int minFaceSamples = 0, maxFaceSamples = 0;
  size_t items = 0;             // face blocks (see "Items" above)
  size_t itemsBaked = 0;        // blocks computed here (the others came from the item cache)
};

// Per-item cache, e.g. ComputeContext::cachedItem: returns the bytes stored under key, or runs make(),
// stores and returns its bytes. make() may throw; the cache must then store nothing.
using ItemCache = std::function<std::vector<uint8_t>(const Hash128& key, const std::function<std::vector<uint8_t>()>& make)>;

// cache: optional per-item cache; nullptr bakes every face. The result does not depend on it.
BakeResult bakeAttributes(const Mesh& in, const color::ColorConfig& cfg, const BakeOptions& opt, Interrupter& intr,
                          const ItemCache* cache = nullptr);

// Texture files referenced by materials that faces of `m` use (sorted, unique), for cache keys.
std::vector<std::string> usedTextureFiles(const Mesh& m);

// Number of sub-triangle samples for a triangle whose UV footprint covers `texels` texels.
int samplesForFootprint(double texels, const BakeOptions& opt);

}  // namespace lodgraph::bake
