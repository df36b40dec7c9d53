// Deterministic software rasterizer for previews, and PNG encoding via OIIO. See preview.hpp.
#include "common/preview.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "lodgraph/error.hpp"

namespace lodgraph {

Image renderPreview(const Mesh& m, const std::function<Rgb(int face)>& colour, int width, int height,
                    OpenMesh::Vec3d dir, const PreviewOptions& opt) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw ComputeError("preview size " + std::to_string(width) + "x" + std::to_string(height) + " out of range");
  Image im;
  im.width = width;
  im.height = height;
  im.channels = opt.alpha ? 4 : 3;
  im.channelNames = opt.alpha ? std::vector<std::string>{"R", "G", "B", "A"} : std::vector<std::string>{"R", "G", "B"};
  im.colorSpace = m.colorSpace;
  im.pixels.assign(size_t(width) * height * im.channels, 0.f);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = opt.background[c];
  if (m.om().n_faces() == 0) return im;

  if (dir.norm() == 0) dir = OpenMesh::Vec3d(0, 0, -1);
  const OpenMesh::Vec3d fwd = dir.normalized();
  OpenMesh::Vec3d up(0, 1, 0);
  if (std::abs(OpenMesh::dot(up, fwd)) > 0.99) up = OpenMesh::Vec3d(0, 0, 1);
  const OpenMesh::Vec3d right = OpenMesh::cross(fwd, up).normalized();
  up = OpenMesh::cross(right, fwd).normalized();

  auto [lo, hi] = m.bounds();
  const OpenMesh::Vec3d centre = (lo + hi) * 0.5;
  double radius = 0.5 * (hi - lo).norm();
  if (radius <= 0) radius = 1;
  const double scale = 0.5 * 0.95 * std::min(width, height) / radius;

  const auto& om = m.om();
  std::vector<std::array<double, 3>> sp(om.n_vertices());
  for (auto v : om.vertices()) {
    OpenMesh::Vec3d q = om.point(v) - centre;
    sp[v.idx()] = {width * 0.5 + OpenMesh::dot(q, right) * scale, height * 0.5 - OpenMesh::dot(q, up) * scale,
                   OpenMesh::dot(q, fwd)};
  }
  std::vector<double> zbuf(size_t(width) * height, std::numeric_limits<double>::infinity());
  for (auto f : om.faces()) {
    Rgb col = colour(f.idx());
    if (col[0] < 0) continue;
    std::array<int, 3> vi;
    int k = 0;
    for (auto v : om.fv_range(f)) vi[k++] = v.idx();
    const auto& a = sp[vi[0]];
    const auto& b = sp[vi[1]];
    const auto& c = sp[vi[2]];
    const OpenMesh::Vec3d p0 = om.point(TriMesh::VertexHandle(vi[0]));
    OpenMesh::Vec3d n = OpenMesh::cross(om.point(TriMesh::VertexHandle(vi[1])) - p0,
                                        om.point(TriMesh::VertexHandle(vi[2])) - p0);
    const double nl = n.norm();
    const double lambert = nl > 0 ? std::abs(OpenMesh::dot(n / nl, fwd)) : 0.0;
    const float shade = float(opt.ambient + (1.0 - opt.ambient) * lambert);
    const double area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if (area == 0) continue;
    const int x0 = std::max(0, int(std::floor(std::min({a[0], b[0], c[0]}))));
    const int x1 = std::min(width - 1, int(std::ceil(std::max({a[0], b[0], c[0]}))));
    const int y0 = std::max(0, int(std::floor(std::min({a[1], b[1], c[1]}))));
    const int y1 = std::min(height - 1, int(std::ceil(std::max({a[1], b[1], c[1]}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        double w0 = (b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px);
        double w1 = (c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px);
        double w2 = (a[0] - px) * (b[1] - py) - (a[1] - py) * (b[0] - px);
        if (area < 0) {
          w0 = -w0;
          w1 = -w1;
          w2 = -w2;
        }
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double s = w0 + w1 + w2;
        const double z = (w0 * a[2] + w1 * b[2] + w2 * c[2]) / s;
        double& zb = zbuf[size_t(y) * width + x];
        if (!(z < zb)) continue;
        zb = z;
        for (int ch = 0; ch < 3; ++ch) im.at(x, y, ch) = col[ch] * shade;
        if (opt.alpha) im.at(x, y, 3) = 1.f;
      }
  }
  return im;
}

std::string encodePng(const Image& im, bool srgb) {
  if (im.width <= 0 || im.height <= 0 || im.channels <= 0) throw ComputeError("encodePng: empty image");
  std::vector<unsigned char> px(size_t(im.width) * im.height * im.channels);
  for (size_t i = 0; i < px.size(); ++i) {
    float v = im.pixels[i];
    const bool isAlpha = im.channels == 4 && i % 4 == 3;
    v = std::clamp(std::isfinite(v) ? v : 0.f, 0.f, 1.f);
    if (srgb && !isAlpha) v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
    px[i] = static_cast<unsigned char>(std::lround(v * 255.f));
  }
  std::vector<unsigned char> buf;
  OIIO::Filesystem::IOVecOutput proxy(buf);
  auto out = OIIO::ImageOutput::create("png");
  if (!out) throw ComputeError("OIIO has no PNG writer");
  OIIO::ImageSpec spec(im.width, im.height, im.channels, OIIO::TypeDesc::UINT8);
  if (!out->set_ioproxy(&proxy)) throw ComputeError("OIIO PNG writer does not support in-memory output");
  spec.attribute("png:compressionLevel", 6);
  if (im.channels == 4) spec.attribute("oiio:UnassociatedAlpha", 1);
  if (!out->open("preview.png", spec)) throw ComputeError("PNG encode failed: " + out->geterror());
  if (!out->write_image(OIIO::TypeDesc::UINT8, px.data())) throw ComputeError("PNG encode failed: " + out->geterror());
  out->close();
  return std::string(buf.begin(), buf.end());
}

}  // namespace lodgraph
