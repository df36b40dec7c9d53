// Image-space LoD metrics: Loubet & Neyret 2017, Fig. 12 (occlusion error in image space). See
// compare.hpp for the definitions.
#include "render/compare.hpp"

#include <algorithm>
#include <cmath>

#include "lodgraph/error.hpp"

namespace lodgraph::render {

namespace {
bool sameCamera(const Camera& a, const Camera& b) {
  if (a.width != b.width || a.height != b.height) return false;
  auto close = [](double x, double y, double s) { return std::abs(x - y) <= 1e-9 * s; };
  const double s = std::max(1.0, std::abs(a.pixelSize) * std::max(a.width, a.height));
  if (!close(a.pixelSize, b.pixelSize, std::max(1e-300, std::abs(a.pixelSize)))) return false;
  for (int k = 0; k < 3; ++k)
    if (!close(a.center[k], b.center[k], s + std::abs(a.center[k])) || !close(a.dir[k], b.dir[k], 1.0) ||
        !close(a.right[k], b.right[k], 1.0) || !close(a.up[k], b.up[k], 1.0))
      return false;
  return true;
}
}  // namespace

std::vector<CameraMetrics> compareRenders(const RenderImages& ref, const RenderImages& lod) {
  if (ref.cameras.size() != lod.cameras.size())
    throw InputError("renders have " + std::to_string(ref.cameras.size()) + " and " + std::to_string(lod.cameras.size()) +
                     " cameras: render both with the same frame and camera params");
  std::vector<CameraMetrics> out;
  for (size_t i = 0; i < ref.cameras.size(); ++i) {
    if (!sameCamera(ref.cameras[i], lod.cameras[i]))
      throw InputError("camera " + std::to_string(i) + " differs between the renders (size or pose): render both with the same "
                       "frame, pixel_size and views");
    const Image &ar = ref.coverage[i], &al = lod.coverage[i], &cr = ref.shaded[i], &cl = lod.shaded[i];
    const size_t np = size_t(ar.width) * ar.height;
    if (ar.pixels.size() != np || al.pixels.size() != np || cr.pixels.size() != np * 4 || cl.pixels.size() != np * 4)
      throw InputError("render images of camera " + std::to_string(i) + " do not match its size");
    CameraMetrics m;
    double sumCol = 0, sumColW = 0, sumW = 0;
    for (size_t p = 0; p < np; ++p) {
      const double a = ar.pixels[p], b = al.pixels[p];
      m.sumRef += a;
      m.sumLod += b;
      if (a > kCoveredThreshold || b > kCoveredThreshold) {
        ++m.objectPixels;
        m.sumAbs += std::abs(a - b);
      }
      if (a > kCoveredThreshold && b > kCoveredThreshold) {
        ++m.bothPixels;
        double e = 0;
        for (int c = 0; c < 3; ++c) e += std::abs(double(cr.pixels[p * 4 + c]) / a - double(cl.pixels[p * 4 + c]) / b);
        e /= 3.0;
        const double w = std::min(a, b);
        sumCol += e;
        sumColW += w * e;
        sumW += w;
      }
    }
    m.coverageError = m.objectPixels ? m.sumAbs / double(m.objectPixels) : 0.0;
    if (m.sumRef > 0) m.coverageBias = (m.sumLod - m.sumRef) / m.sumRef;
    else {
      m.refEmpty = true;
      m.coverageBias = m.sumLod > 0 ? 1.0 : 0.0;
    }
    m.colorError = m.bothPixels ? sumCol / double(m.bothPixels) : 0.0;
    m.colorErrorWeighted = sumW > 0 ? sumColW / sumW : 0.0;
    out.push_back(m);
  }
  return out;
}

nlohmann::json metricsTable(const std::vector<CameraMetrics>& ms) {
  nlohmann::json per = nlohmann::json::array();
  double e = 0, b = 0, c = 0, cw = 0, sr = 0, sl = 0, sa = 0;
  uint64_t obj = 0;
  bool refEmpty = false;
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& m = ms[i];
    per.push_back({{"camera", i},
                   {"coverage_error", m.coverageError},
                   {"coverage_bias", m.coverageBias},
                   {"color_error", m.colorError},
                   {"color_error_weighted", m.colorErrorWeighted},
                   {"object_pixels", m.objectPixels},
                   {"both_covered_pixels", m.bothPixels},
                   {"sum_alpha_ref", m.sumRef},
                   {"sum_alpha_lod", m.sumLod},
                   {"reference_empty", m.refEmpty}});
    e += m.coverageError;
    b += m.coverageBias;
    c += m.colorError;
    cw += m.colorErrorWeighted;
    sr += m.sumRef;
    sl += m.sumLod;
    sa += m.sumAbs;
    obj += m.objectPixels;
    refEmpty = refEmpty || m.refEmpty;
  }
  const double n = ms.empty() ? 1.0 : double(ms.size());
  nlohmann::json j;
  j["cameras"] = per;
  j["mean"] = {{"coverage_error", e / n}, {"coverage_bias", b / n}, {"color_error", c / n}, {"color_error_weighted", cw / n}};
  j["pooled"] = {{"coverage_error", obj ? sa / double(obj) : 0.0},
                 {"coverage_bias", sr > 0 ? (sl - sr) / sr : (sl > 0 ? 1.0 : 0.0)},
                 {"object_pixels", obj}};
  j["covered_threshold"] = kCoveredThreshold;
  j["reference_empty"] = refEmpty;
  return j;
}

Image coverageHeatmap(const Image& ref, const Image& lod, double scale) {
  if (ref.width != lod.width || ref.height != lod.height || ref.channels != 1 || lod.channels != 1)
    throw InputError("heat map: coverage images differ in size");
  if (!(scale > 0)) throw ParamError("heatmap_scale", "must be > 0");
  Image h;
  h.width = ref.width;
  h.height = ref.height;
  h.channels = 3;
  h.channelNames = {"R", "G", "B"};
  h.colorSpace = "display";
  h.pixels.resize(size_t(h.width) * h.height * 3);
  for (size_t p = 0; p < size_t(h.width) * h.height; ++p) {
    const double d = std::clamp((double(lod.pixels[p]) - double(ref.pixels[p])) / scale, -1.0, 1.0);
    float r = 1.f, g = 1.f, b = 1.f;
    if (d > 0) {
      g = b = float(1.0 - d);
    } else {
      r = g = float(1.0 + d);
    }
    h.pixels[p * 3] = r;
    h.pixels[p * 3 + 1] = g;
    h.pixels[p * 3 + 2] = b;
  }
  return h;
}

}  // namespace lodgraph::render
