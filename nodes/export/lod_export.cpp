// LoD chain outputs: Loubet & Neyret 2017 Sec. 6.2 (transition data) and Sec. 6.3 / Fig. 12 (storage).
#include "export/lod_export.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "lodgraph/error.hpp"

namespace lodgraph::lodexport {

std::vector<int32_t> subsetVertexMap(const Mesh& full, const std::vector<uint8_t>& keep, const Mesh& sub) {
  if (keep.size() != full.faceCount())
    throw ComputeError("subsetVertexMap: " + std::to_string(keep.size()) + " flags for " + std::to_string(full.faceCount()) + " faces");
  std::vector<int32_t> map(full.vertexCount(), -1);
  size_t j = 0;
  for (auto f : full.om().faces()) {
    if (!keep[size_t(f.idx())]) continue;
    if (j >= sub.faceCount()) throw ComputeError("subsetVertexMap: the subset has fewer faces than kept faces");
    TriMesh::FaceHandle g(int(j++));
    TriMesh::VertexHandle fv[3];
    int n = 0;
    for (auto v : full.om().fv_range(f)) fv[n++] = v;
    for (auto gv : sub.om().fv_range(g)) {
      const auto& p = sub.om().point(gv);
      int hit = -1;
      for (int i = 0; i < 3 && hit < 0; ++i)
        if (full.om().point(fv[i]) == p) hit = i;
      if (hit < 0) throw ComputeError("subsetVertexMap: face " + std::to_string(j - 1) + " of the subset does not match face " +
                                      std::to_string(f.idx()));
      int32_t& m = map[size_t(fv[hit].idx())];
      if (m < 0) m = gv.idx();  // a vertex split off a non-manifold edge keeps its first copy
    }
  }
  if (j != sub.faceCount()) throw ComputeError("subsetVertexMap: the subset has more faces than kept faces");
  return map;
}

namespace {

float srgbEncode(float v) {
  v = std::clamp(v, 0.f, 1.f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}
float srgbDecode(float v) { return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f); }

void appendf(std::string& s, const char* fmt, double a, double b, double c) {
  char buf[128];
  int n = std::snprintf(buf, sizeof buf, fmt, a, b, c);
  s.append(buf, size_t(n));
}

}  // namespace

int cutoutMaterial(const Mesh& m, TriMesh::FaceHandle f) {
  const int32_t mi = m.material[f];
  if (mi < 0 || size_t(mi) >= m.materials.size() || m.materials[size_t(mi)].alphaMap.path.empty()) return -1;
  return mi;
}

size_t cutoutFaceCount(const Mesh& m) {
  size_t n = 0;
  for (auto f : m.om().faces()) n += cutoutMaterial(m, f) >= 0;
  return n;
}

ObjFiles writeObj(const Mesh& m, const std::string& mtlFileName, int levels, const ObjCutouts* cutouts) {
  if (levels < 2 || levels > 256) throw ParamError("albedo_levels", "must be in [2, 256]");
  struct Group {
    std::array<int, 3> q;
    int material;  // -1: per-face coverage; else the cut-out material
    double spec[3] = {0, 0, 0};
    double coverage = 0;
    size_t faces = 0;
  };
  std::vector<Group> groups;
  std::map<std::pair<std::array<int, 3>, int>, size_t> index;
  std::vector<uint32_t> faceGroup(m.faceCount());
  ObjFiles out;
  for (auto f : m.om().faces()) {
    const Rgb& a = m.albedo[f];
    std::array<int, 3> q;
    for (int c = 0; c < 3; ++c) q[c] = int(std::lround(srgbEncode(a[c]) * float(levels - 1)));
    const int cm = cutouts ? cutoutMaterial(m, f) : -1;  // a face keeps its cut-out (cut-out mode only)
    if (cm >= 0) ++out.cutoutFaces;
    auto [it, added] = index.emplace(std::make_pair(q, cm), groups.size());
    if (added) groups.push_back({q, cm});
    Group& g = groups[it->second];
    const Rgb& s = m.specular[f];
    for (int c = 0; c < 3; ++c) g.spec[c] += s[c];
    g.coverage += m.coverage[f];
    ++g.faces;
    faceGroup[size_t(f.idx())] = uint32_t(it->second);
  }
  auto name = [&](const Group& g) {
    char buf[32];
    int c[3];
    for (int i = 0; i < 3; ++i) c[i] = int(std::lround(double(g.q[i]) * 255.0 / double(levels - 1)));
    if (g.material < 0)
      std::snprintf(buf, sizeof buf, "a_%02x%02x%02x", c[0], c[1], c[2]);
    else
      std::snprintf(buf, sizeof buf, "a_%02x%02x%02x_%d", c[0], c[1], c[2], g.material);
    return std::string(buf);
  };
  // The alpha map's path as written into the MTL: relative to the OBJ's folder when both are absolute.
  auto mapPath = [&](const std::string& p) {
    namespace fs = std::filesystem;
    fs::path tp(p);
    if (cutouts && !cutouts->relativeTo.empty() && tp.is_absolute()) {
      fs::path rel = tp.lexically_normal().lexically_relative(fs::path(cutouts->relativeTo).lexically_normal());
      if (!rel.empty() && !rel.has_root_path()) return rel.generic_string();
    }
    return tp.generic_string();
  };
  out.materials = groups.size();
  std::string& mtl = out.mtl;
  mtl = "# lodgraph ExportObj: one material per quantized albedo (" + std::to_string(levels) +
        " sRGB steps per channel); Kd/Ks linear in working colour space " + (m.colorSpace.empty() ? std::string("(unknown)") : m.colorSpace) + "\n";
  if (out.cutoutFaces)
    mtl += "# materials a_RRGGBB_<k> keep the cut-out of the input material k: map_d is its alpha map (alpha channel), "
           "d its opacity\n";
  for (const Group& g : groups) {
    mtl += "\nnewmtl " + name(g) + "\n";
    float kd[3];
    for (int c = 0; c < 3; ++c) kd[c] = srgbDecode(float(g.q[c]) / float(levels - 1));
    appendf(mtl, "Kd %.6g %.6g %.6g\n", kd[0], kd[1], kd[2]);
    const double n = double(g.faces);
    appendf(mtl, "Ks %.6g %.6g %.6g\n", g.spec[0] / n, g.spec[1] / n, g.spec[2] / n);
    char buf[96];
    if (g.material < 0) {
      std::snprintf(buf, sizeof buf, "d %.6g\nillum 2\n", g.coverage / n);
      mtl += buf;
    } else {
      const Material& mat = m.materials[size_t(g.material)];
      if (mat.alphaCutoff >= 0) {
        std::snprintf(buf, sizeof buf, "# alpha-tested at cutoff %.6g (input material '", double(mat.alphaCutoff));
        mtl += buf + mat.name + "')\n";
      } else {
        mtl += "# alpha-blended (input material '" + mat.name + "')\n";
      }
      std::snprintf(buf, sizeof buf, "d %.6g\nillum 2\n", double(mat.opacity));
      mtl += buf;
      mtl += "map_d " + mapPath(mat.alphaMap.path) + "\n";
    }
  }
  std::string& obj = out.obj;
  obj.reserve(m.vertexCount() * 40 + m.faceCount() * 30);
  obj = "# lodgraph ExportObj: " + std::to_string(m.vertexCount()) + " vertices, " + std::to_string(m.faceCount()) +
        " triangles, faces in the order of the LoD's PLY\nmtllib " + mtlFileName + "\n";
  // std::to_chars(general, 9) prints exactly what printf("%.9g") prints, several times faster.
  char buf[200];
  for (auto v : m.om().vertices()) {
    const auto& p = m.om().point(v);
    char* e = buf;
    *e++ = 'v';
    for (int c = 0; c < 3; ++c) {
      *e++ = ' ';
      e = std::to_chars(e, buf + sizeof buf, p[c], std::chars_format::general, 9).ptr;
    }
    *e++ = '\n';
    obj.append(buf, size_t(e - buf));
  }
  // Texture coordinates of the cut-out faces' corners, deduplicated by value in first-use order.
  std::vector<uint32_t> cornerVt;  // 3 per face (0: none), 1-based vt index
  if (out.cutoutFaces) {
    cornerVt.assign(3 * m.faceCount(), 0);
    std::map<std::pair<float, float>, uint32_t> vtIndex;
    for (auto f : m.om().faces()) {
      if (groups[faceGroup[size_t(f.idx())]].material < 0) continue;
      int k = 0;
      for (auto h : m.om().fh_range(f)) {
        const auto tc = m.om().texcoord2D(h);
        auto [it, added] = vtIndex.emplace(std::make_pair(tc[0], tc[1]), uint32_t(vtIndex.size() + 1));
        if (added) {
          char* e = buf;
          *e++ = 'v';
          *e++ = 't';
          for (int c = 0; c < 2; ++c) {
            *e++ = ' ';
            e = std::to_chars(e, buf + sizeof buf, tc[c], std::chars_format::general, 9).ptr;
          }
          *e++ = '\n';
          obj.append(buf, size_t(e - buf));
        }
        if (k < 3) cornerVt[3 * size_t(f.idx()) + size_t(k)] = it->second;
        ++k;
      }
    }
  }
  int64_t current = -1;
  for (auto f : m.om().faces()) {
    const uint32_t g = faceGroup[size_t(f.idx())];
    if (int64_t(g) != current) {
      obj += "usemtl " + name(groups[g]) + "\n";
      current = g;
    }
    const bool withVt = groups[g].material >= 0;
    auto number = [&obj](uint32_t x) {
      char d[12];
      obj.append(d, size_t(std::to_chars(d, d + sizeof d, x).ptr - d));
    };
    obj += 'f';
    int k = 0;
    for (auto v : m.om().fv_range(f)) {
      if (k == 3) break;  // triangles
      obj += ' ';
      number(uint32_t(v.idx() + 1));
      if (withVt) {
        obj += '/';
        number(cornerVt[3 * size_t(f.idx()) + size_t(k)]);
      }
      ++k;
    }
    obj += '\n';
  }
  return out;
}

}  // namespace lodgraph::lodexport
