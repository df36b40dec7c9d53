// Image-space appearance metrics of a LoD against the reference (Loubet & Neyret 2017, Fig. 12:
// "occlusion errors were measured in image space"; issue 8's metrics).
//
// Per camera, over coverage images α_ref, α_lod of identical cameras:
//   coverage_error = mean |α_ref − α_lod| over the object pixels, those with α_ref > τ or α_lod > τ
//                    (τ = 1e-3); 0 when no pixel is covered
//   coverage_bias  = (Σ α_lod − Σ α_ref) / Σ α_ref over all pixels (0 if both sums are 0; +inf/NaN
//                    are avoided: Σα_ref = 0 < Σα_lod gives bias = 1 and a flag)
//   color_error    = mean over pixels with both α > τ of (1/3) Σ_c |C_ref,c/α_ref − C_lod,c/α_lod|
//                    (un-premultiplied linear RGB of the shaded pass: the colour where both are
//                    covered, independent of the coverage difference)
//   color_error_weighted = the same mean weighted by min(α_ref, α_lod) (less sensitive to the
//                    noisy colour of barely covered pixels)
// Averages over cameras: the arithmetic mean of each per-camera value, and pooled values
// (sums over all cameras' pixels) for the coverage error and bias.
// Heat map: signed α_lod − α_ref per pixel, white at 0, red where the LoD covers more, blue where
// it covers less, saturated at ±scale.
#pragma once
#include <nlohmann/json.hpp>

#include "lodgraph/data/image.hpp"
#include "render/render_core.hpp"

namespace lodgraph::render {

struct CameraMetrics {
  double coverageError = 0, coverageBias = 0, colorError = 0, colorErrorWeighted = 0;
  double sumRef = 0, sumLod = 0, sumAbs = 0;
  uint64_t objectPixels = 0, bothPixels = 0;
  bool refEmpty = false;
};

constexpr double kCoveredThreshold = 1e-3;

// Throws InputError when the renders do not share cameras (same count, sizes, poses).
std::vector<CameraMetrics> compareRenders(const RenderImages& ref, const RenderImages& lod);
nlohmann::json metricsTable(const std::vector<CameraMetrics>& m);

// RGB heat map of α_lod − α_ref (linear values meant for direct 8-bit display, no OETF).
Image coverageHeatmap(const Image& ref, const Image& lod, double scale);

}  // namespace lodgraph::render
