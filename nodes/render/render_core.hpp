// Deterministic CPU renderer for appearance evaluation (issue 8): a reference mesh alpha-tested with
// its textures, or a LoD = mesh + microflake volume, seen by orthographic cameras.
//
// Paper: Loubet & Neyret 2017, Sec. 6.3 "Rendering" (LoDs rendered as meshes with per-triangle
// diffuse + specular SGGX reflectance and heterogeneous microflake media with the SGGX phase
// functions [HDCD15]) and Fig. 12 (occlusion error measured in image space).
//
// Model (documented approximations of the paper's Mitsuba set-up):
//  * Coverage α = 1 − T per sample: T = 0 if the primary ray hits an (alpha-accepted) triangle,
//    times the volume transmittance exp(−∫ ρ σ(ω) dt) up to that hit (the mesh occludes the volume).
//    σ(ω) = sqrt(ωᵀ S ω), S the per-voxel SGGX matrix (sggx_diag, sggx_offdiag; S = I when absent).
//    The volume is piecewise constant per voxel (the paper does not interpolate spatially, Sec. 6.2),
//    so it is integrated exactly by a 3D DDA over the voxels (no step-size error), skipping empty
//    8³ leaf blocks. A sample stops marching once T < 1e-6.
//  * Alpha: "textures" mode looks the alpha map up at the hit UV (OIIO TextureSystem, bilinear, level 0,
//    periodic wrap, the rules of BakeAttributes: channel 3 of a 4-channel map, 1 of 2, else 0, times
//    Material::opacity). MASK materials (alphaCutoff ≥ 0) accept iff α ≥ cutoff; blended materials
//    treat α as coverage stochastically: a hit is accepted iff u < α, u a counter-based random number
//    of (sample, face), so E[coverage] is the texture's mean alpha. Faces without an alpha map use
//    the material constants (BakeAttributes' rule) or, without material, the per-face `coverage`.
//    "faces" mode (LoD meshes) uses the per-face `coverage` stochastically.
//  * Shading (premultiplied linear RGB, the mesh's / volume's working colour space): a sun (a
//    directional light of irradiance E, white) and a uniform white sky of radiance L over the full
//    sphere, without sky occlusion (ambient term). Sun visibility is traced (alpha-tested mesh +
//    volume transmittance).
//      mesh: diffuse a_d·(E/π·max(0, n·l)·V + L) with n the geometric normal turned toward the
//      viewer (two-sided), plus specular a_s·(E·V·D_S(h)/(4 σ_S(n) max(n·v, 0.05)) + L): a microfacet
//      BRDF with the per-face SGGX matrix as NDF [HDCD15] (no Fresnel, G = 1).
//      volume: single scattering toward the sun at one point per sample, chosen ∝ extinction along
//      the ray (unbiased), with the diffuse SGGX phase function [HDCD15] evaluated stochastically
//      (one visible normal sampled from D_ωo, value max(0, l·m)/π; Heitz et al.'s estimator) and the
//      specular SGGX phase function D(h)/(4σ(ωo)) when a specular_albedo grid exists; plus the sky
//      term a·L·(1 − T) integrated exactly per voxel (both SGGX phase functions integrate to 1 over
//      the sphere for diffuse; specular sky = a_s·L likewise).
//  * Sampling: spp rounded up to n², stratified n×n jitter per pixel; all random numbers are
//    counter-based (seed, camera, pixel, sample, purpose, face): same bytes for any thread count.
#pragma once
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/data/image.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/interrupter.hpp"

namespace lodgraph::render {

using V3 = std::array<double, 3>;

// An orthographic camera: rays travel along `dir`; pixel (x, y) (y = 0 the top row) covers the
// world square centre + right·(x − W/2 .. x+1 − W/2)·ps + up·(H/2 − y − 1 .. H/2 − y)·ps.
struct Camera {
  V3 center{}, dir{0, 0, -1}, right{1, 0, 0}, up{0, 1, 0};
  double pixelSize = 1;
  int width = 1, height = 1;
  bool operator==(const Camera&) const = default;
};

enum class Views { Orbit, Axes };  // Orbit: 8 around + 2 elevated; Axes: ±x, ±y, ±z
struct CameraOptions {
  Views views = Views::Orbit;
  int upAxis = 1;            // 0 x, 1 y, 2 z (the "around" axis of Orbit)
  double pixelSize = 0;      // world units; <= 0: from imageSize
  int imageSize = 256;       // pixels of the largest image side when pixelSize <= 0
  int margin = 2;            // pixels of empty border
  int maxImageSide = 8192;   // larger images are a ParamError("pixel_size")
};

// Cameras framing the box [lo, hi] (identical boxes → identical cameras).
std::vector<Camera> makeCameras(const V3& lo, const V3& hi, const CameraOptions& opt);

enum class AlphaSource { Textures, Faces };

struct RenderOptions {
  int spp = 16;                          // samples per pixel (rounded up to a square)
  uint64_t seed = 0;
  AlphaSource alpha = AlphaSource::Textures;
  V3 sunDirection{0.3, 1.0, 0.2};        // toward the sun (normalised internally)
  double sunIrradiance = 2.5;            // E, linear units
  double skyRadiance = 0.4;              // L, linear units
  bool shading = true;                   // false: coverage only (shaded pass left black)
};

// One render: per camera a coverage image (1 channel "A") and a shaded image (RGBA, premultiplied,
// linear; A = coverage).
struct RenderImages {
  std::vector<Camera> cameras;
  std::vector<Image> coverage;
  std::vector<Image> shaded;
  std::string colorSpace;
  nlohmann::json info = nlohmann::json::object();  // spp, rays, options
};

void serializeRenderImages(const RenderImages& r, ByteWriter& w);
std::shared_ptr<const RenderImages> deserializeRenderImages(ByteReader& r);
size_t renderImagesBytes(const RenderImages& r);
void registerRenderImagesType();

struct RenderStats {
  uint64_t primaryRays = 0;   // camera samples
  uint64_t shadowRays = 0;
  uint64_t voxelSteps = 0;    // DDA voxel visits (primary + shadow)
};

// Renders `mesh` and/or `volume` (either may be null). Throws InputError on bad data (missing
// alpha texture, non-linear volume transform, mismatched grids), ParamError on bad options.
RenderImages renderScene(const Mesh* mesh, const Volume* volume, const std::vector<Camera>& cams,
                         const RenderOptions& opt, Interrupter& intr, RenderStats* stats = nullptr);

// Bounds of a mesh ∪ the active voxels of a volume's density grid (world units). False if empty.
bool sceneBounds(const Mesh* mesh, const Volume* volume, V3& lo, V3& hi);

// Alpha map files the render reads in Textures mode (for the cache key).
std::vector<std::string> alphaTextureFiles(const Mesh& m);

}  // namespace lodgraph::render

namespace lodgraph {
LODGRAPH_VALUE_TYPE(render::RenderImages, "Renders");
}  // namespace lodgraph
