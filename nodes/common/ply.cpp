// PLY writer (lodgraph face attributes) and general PLY reader. See ply.hpp.
#include "common/ply.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "lodgraph/error.hpp"

namespace lodgraph {

namespace {
const char* kFaceFloatNames[13] = {"albedo_r", "albedo_g", "albedo_b", "specular_r", "specular_g",
                                   "specular_b", "sggx_xx", "sggx_yy", "sggx_zz", "sggx_xy",
                                   "sggx_xz", "sggx_yz", "coverage"};

template <class T>
void put(std::string& out, T v) {
  static_assert(std::endian::native == std::endian::little);
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
}  // namespace

std::string writePlyBytes(const Mesh& m, const PlyOptions& opt) {
  const auto& om = m.om();
  if (!opt.faceColors.empty() && opt.faceColors.size() != om.n_faces())
    throw ComputeError("PLY face colours: " + std::to_string(opt.faceColors.size()) + " colours for " +
                       std::to_string(om.n_faces()) + " faces");
  std::string out;
  out += "ply\nformat binary_little_endian 1.0\ncomment lodgraph\n";
  if (!opt.comment.empty()) {
    std::string c = opt.comment;
    for (char& ch : c)
      if (ch == '\n' || ch == '\r') ch = ' ';
    out += "comment " + c + "\n";
  }
  out += "element vertex " + std::to_string(om.n_vertices()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  out += "element face " + std::to_string(om.n_faces()) + "\n";
  out += "property list uchar int vertex_indices\n";
  if (opt.attributes)
    for (const char* n : kFaceFloatNames) out += std::string("property float ") + n + "\n";
  if (!opt.faceColors.empty()) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  // Cut-outs: per-face alpha map index (into the sorted alpha map files of the used materials), -1 if none.
  std::vector<int32_t> faceMap;
  if (!opt.alphaMaps.empty()) {
    const auto& files = opt.alphaMaps;
    faceMap.assign(om.n_faces(), -1);
    for (auto f : om.faces()) {
      const int32_t mi = m.material[f];
      if (mi < 0 || size_t(mi) >= m.materials.size()) continue;
      const std::string& path = m.materials[size_t(mi)].alphaMap.path;
      auto it = std::lower_bound(files.begin(), files.end(), path);
      if (!path.empty() && it != files.end() && *it == path) faceMap[size_t(f.idx())] = int32_t(it - files.begin());
    }
    out += "property list uchar float texcoord\nproperty int alpha_map\n";
  }
  out += "end_header\n";
  out.reserve(out.size() + om.n_vertices() * 12 + om.n_faces() * (13 + 52 + 3));
  for (auto v : om.vertices()) {
    const auto& p = om.point(v);
    for (int i = 0; i < 3; ++i) put<float>(out, float(p[i]));
  }
  for (auto f : om.faces()) {
    put<uint8_t>(out, 3);
    for (auto v : om.fv_range(f)) put<int32_t>(out, v.idx());
    if (opt.attributes) {
      const Rgb& a = m.albedo[f];
      const Rgb& s = m.specular[f];
      const Sggx& g = m.sggx[f];
      for (float x : a) put<float>(out, x);
      for (float x : s) put<float>(out, x);
      for (float x : g) put<float>(out, x);
      put<float>(out, m.coverage[f]);
    }
    if (!opt.faceColors.empty())
      for (uint8_t c : opt.faceColors[f.idx()]) put<uint8_t>(out, c);
    if (!faceMap.empty()) {
      const int32_t k = faceMap[size_t(f.idx())];
      put<uint8_t>(out, k >= 0 ? 6 : 0);
      if (k >= 0)
        for (auto h : om.fh_range(f)) {
          const auto tc = om.texcoord2D(h);
          put<float>(out, tc[0]);
          put<float>(out, tc[1]);
        }
      put<int32_t>(out, k);
    }
  }
  return out;
}

namespace {

enum class PType { I8, U8, I16, U16, I32, U32, F32, F64 };
int typeSize(PType t) {
  switch (t) {
    case PType::I8: case PType::U8: return 1;
    case PType::I16: case PType::U16: return 2;
    case PType::I32: case PType::U32: case PType::F32: return 4;
    case PType::F64: return 8;
  }
  return 0;
}
bool parseType(const std::string& s, PType& t) {
  if (s == "char" || s == "int8") t = PType::I8;
  else if (s == "uchar" || s == "uint8") t = PType::U8;
  else if (s == "short" || s == "int16") t = PType::I16;
  else if (s == "ushort" || s == "uint16") t = PType::U16;
  else if (s == "int" || s == "int32") t = PType::I32;
  else if (s == "uint" || s == "uint32") t = PType::U32;
  else if (s == "float" || s == "float32") t = PType::F32;
  else if (s == "double" || s == "float64") t = PType::F64;
  else return false;
  return true;
}

struct Prop {
  std::string name;
  PType type = PType::F32;
  bool list = false;
  PType countType = PType::U8;
};
struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Prop> props;
};

enum class Fmt { Ascii, LE, BE };

class Source {
 public:
  Source(std::string_view d, size_t pos, Fmt f, const std::string& name) : d_(d), pos_(pos), fmt_(f), name_(name) {}
  size_t remaining() const { return d_.size() - pos_; }
  double read(PType t) {
    if (fmt_ == Fmt::Ascii) return readAscii();
    const int n = typeSize(t);
    if (pos_ + n > d_.size()) throw InputError("unexpected end of binary data", name_);
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    pos_ += n;
    if (fmt_ == Fmt::BE) std::reverse(b, b + n);
    switch (t) {
      case PType::I8: { int8_t v; std::memcpy(&v, b, 1); return v; }
      case PType::U8: return b[0];
      case PType::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
      case PType::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
      case PType::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
      case PType::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
      case PType::F32: { float v; std::memcpy(&v, b, 4); return v; }
      case PType::F64: { double v; std::memcpy(&v, b, 8); return v; }
    }
    return 0;
  }

 private:
  double readAscii() {
    while (pos_ < d_.size() && std::isspace(static_cast<unsigned char>(d_[pos_]))) ++pos_;
    if (pos_ >= d_.size()) throw InputError("unexpected end of ascii data", name_);
    size_t e = pos_;
    while (e < d_.size() && !std::isspace(static_cast<unsigned char>(d_[e]))) ++e;
    std::string tok(d_.substr(pos_, e - pos_));
    pos_ = e;
    char* end = nullptr;
    double v = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size()) throw InputError("bad number '" + tok + "' in ascii data", name_);
    return v;
  }
  std::string_view d_;
  size_t pos_;
  Fmt fmt_;
  const std::string& name_;
};

// A number read from the file, for messages (never casts a NaN or huge value to an integer).
std::string numStr(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// A list length: a whole number in [0, 1e6] (fuzzing found NaN / negative / fractional lengths
// of float-typed list counts reaching a size_t cast).
size_t listLength(double nd, const std::string& what, const std::string& name) {
  if (!(nd >= 0 && nd <= 1e6) || nd != std::floor(nd))
    throw InputError(what + ": bad list length " + numStr(nd), name);
  return size_t(nd);
}

// Refuses an element count the remaining data cannot hold, before anything is allocated: every
// item takes at least one byte per property in binary files (a fixed-size value or a list length)
// and one character plus a separator per property in ascii files.
void checkElementCount(const Element& el, Fmt fmt, size_t remaining, const std::string& name) {
  size_t minBytes = 0;
  for (const Prop& p : el.props) minBytes += fmt == Fmt::Ascii ? 2 : size_t(typeSize(p.list ? p.countType : p.type));
  if (el.count == 0 || minBytes == 0) return;
  if (el.count > (remaining + 1) / minBytes)
    throw InputError("element '" + el.name + "' declares " + std::to_string(el.count) + " items but only " +
                         std::to_string(remaining) + " bytes of data follow the header",
                     name);
}

}  // namespace

io::MeshSoup readPlySoup(std::string_view d, const std::string& name) {
  io::MeshSoup s;
  s.sourceName = name;
  // Header.
  if (d.substr(0, 3) != "ply") throw InputError("not a PLY file (no 'ply' magic)", name + ":1");
  size_t pos = 0;
  int line = 0;
  Fmt fmt = Fmt::Ascii;
  bool haveFormat = false, ended = false;
  std::vector<Element> elems;
  while (pos < d.size()) {
    size_t e = d.find('\n', pos);
    if (e == std::string_view::npos) break;
    std::string l(d.substr(pos, e - pos));
    pos = e + 1;
    ++line;
    if (!l.empty() && l.back() == '\r') l.pop_back();
    std::istringstream ls(l);
    std::string kw;
    ls >> kw;
    const std::string where = name + ":" + std::to_string(line);
    if (kw == "ply" || kw == "comment" || kw == "obj_info" || kw.empty()) continue;
    if (kw == "format") {
      std::string f, ver;
      ls >> f >> ver;
      if (f == "ascii") fmt = Fmt::Ascii;
      else if (f == "binary_little_endian") fmt = Fmt::LE;
      else if (f == "binary_big_endian") fmt = Fmt::BE;
      else throw InputError("unknown PLY format '" + f + "'", where);
      haveFormat = true;
    } else if (kw == "element") {
      Element el;
      long long n = -1;
      ls >> el.name >> n;
      if (el.name.empty() || n < 0) throw InputError("bad element line", where);
      el.count = size_t(n);
      elems.push_back(el);
    } else if (kw == "property") {
      if (elems.empty()) throw InputError("property before any element", where);
      Prop p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.list = true;
        if (!parseType(ct, p.countType) || !parseType(it, p.type)) throw InputError("bad list property types", where);
      } else {
        if (!parseType(t, p.type)) throw InputError("unknown property type '" + t + "'", where);
        ls >> p.name;
      }
      if (p.name.empty()) throw InputError("property without a name", where);
      elems.back().props.push_back(p);
    } else if (kw == "end_header") {
      ended = true;
      break;
    } else {
      throw InputError("unknown header keyword '" + kw + "'", where);
    }
  }
  if (!ended) throw InputError("PLY header has no end_header", name);
  if (!haveFormat) throw InputError("PLY header has no format line", name);

  Source src(d, pos, fmt, name);
  bool haveVertex = false;
  std::vector<float> faceAttr[13];
  bool faceAttrPresent[13] = {};
  std::vector<uint32_t> vertexIndices;
  bool vertexUv = false;  // s.uvs[0, nv) are per-vertex UVs (face texcoord lists append after them)
  for (const Element& el : elems) {
    if (el.name != "vertex" && el.name != "face" && el.props.empty()) continue;  // nothing to read
    checkElementCount(el, fmt, src.remaining(), name);
    if (el.name == "vertex") {
      if (haveVertex) throw InputError("more than one vertex element", name);
      haveVertex = true;
      int ix = -1, iy = -1, iz = -1, iu = -1, iv = -1;
      for (size_t k = 0; k < el.props.size(); ++k) {
        const auto& n = el.props[k].name;
        if (n == "x") ix = int(k);
        else if (n == "y") iy = int(k);
        else if (n == "z") iz = int(k);
        else if (n == "u" || n == "s" || n == "texture_u" || n == "texture_s") iu = int(k);
        else if (n == "v" || n == "t" || n == "texture_v" || n == "texture_t") iv = int(k);
      }
      if (ix < 0 || iy < 0 || iz < 0) throw InputError("vertex element lacks x, y or z", name);
      const bool uv = iu >= 0 && iv >= 0;
      s.positions.resize(el.count);
      if (uv) s.uvs.resize(el.count);
      vertexUv = uv;
      std::vector<double> vals(el.props.size());
      for (size_t i = 0; i < el.count; ++i) {
        for (size_t k = 0; k < el.props.size(); ++k) {
          const Prop& p = el.props[k];
          if (p.list) {
            size_t n = listLength(src.read(p.countType), "vertex " + std::to_string(i), name);
            for (size_t j = 0; j < n; ++j) src.read(p.type);
            vals[k] = 0;
          } else {
            vals[k] = src.read(p.type);
          }
        }
        s.positions[i] = OpenMesh::Vec3d(vals[ix], vals[iy], vals[iz]);
        if (!std::isfinite(vals[ix]) || !std::isfinite(vals[iy]) || !std::isfinite(vals[iz]))
          throw InputError("vertex " + std::to_string(i) + " has a non-finite coordinate", name);
        if (uv) s.uvs[i] = OpenMesh::Vec2f(float(vals[iu]), float(vals[iv]));
      }
    } else if (el.name == "face") {
      if (!haveVertex) throw InputError("face element before the vertex element", name);
      int iidx = -1;
      int attrIdx[13];
      std::fill(attrIdx, attrIdx + 13, -1);
      int itex = -1;
      for (size_t k = 0; k < el.props.size(); ++k) {
        const auto& n = el.props[k].name;
        if ((n == "vertex_indices" || n == "vertex_index") && el.props[k].list) iidx = int(k);
        if (n == "texcoord" && el.props[k].list) itex = int(k);
        for (int a = 0; a < 13; ++a)
          if (n == kFaceFloatNames[a] && !el.props[k].list) attrIdx[a] = int(k);
      }
      if (iidx < 0) throw InputError("face element lacks a vertex_indices list", name);
      bool allAttr = true;
      for (int a = 0; a < 13; ++a) allAttr = allAttr && attrIdx[a] >= 0;
      std::vector<double> vals(el.props.size());
      std::vector<uint32_t> poly;
      std::vector<float> tex;
      const size_t nv = s.positions.size();
      for (size_t i = 0; i < el.count; ++i) {
        for (size_t k = 0; k < el.props.size(); ++k) {
          const Prop& p = el.props[k];
          if (p.list) {
            size_t n = listLength(src.read(p.countType), "face " + std::to_string(i), name);
            if (int(k) == iidx) {
              poly.resize(n);
              for (size_t j = 0; j < n; ++j) {
                double vi = src.read(p.type);
                if (!(vi >= 0 && vi < double(nv)) || vi != std::floor(vi))
                  throw InputError("face " + std::to_string(i) + ": vertex index " + numStr(vi) +
                                   " out of range (" + std::to_string(nv) + " vertices)", name);
                poly[j] = uint32_t(vi);
              }
            } else if (int(k) == itex) {
              tex.resize(n);
              for (size_t j = 0; j < n; ++j) tex[j] = float(src.read(p.type));
            } else {
              for (size_t j = 0; j < n; ++j) src.read(p.type);
            }
          } else {
            vals[k] = src.read(p.type);
          }
        }
        if (poly.size() < 3) throw InputError("face " + std::to_string(i) + " has fewer than 3 vertices", name);
        const bool faceTex = itex >= 0 && tex.size() == 2 * poly.size();
        const int32_t srcIdx = int32_t(s.facesRead++);
        for (size_t k = 1; k + 1 < poly.size(); ++k) {
          const size_t c[3] = {0, k, k + 1};
          for (size_t j : c) {
            io::SoupCorner sc;
            sc.position = int32_t(poly[j]);
            if (faceTex) {
              sc.uv = int32_t(s.uvs.size());
              s.uvs.emplace_back(tex[2 * j], tex[2 * j + 1]);
            } else if (vertexUv) {
              sc.uv = int32_t(poly[j]);
            }
            s.corners.push_back(sc);
          }
          s.triMaterial.push_back(-1);
          s.triSource.push_back(srcIdx);
          if (allAttr)
            for (int a = 0; a < 13; ++a) faceAttr[a].push_back(float(vals[attrIdx[a]]));
        }
      }
      if (allAttr) std::fill(faceAttrPresent, faceAttrPresent + 13, true);
    } else {
      for (size_t i = 0; i < el.count; ++i)
        for (const Prop& p : el.props) {
          if (p.list) {
            size_t n = listLength(src.read(p.countType), el.name + " " + std::to_string(i), name);
            for (size_t j = 0; j < n; ++j) src.read(p.type);
          } else {
            src.read(p.type);
          }
        }
    }
  }
  if (!haveVertex) throw InputError("PLY has no vertex element", name);
  if (faceAttrPresent[0] && faceAttr[0].size() != s.trianglesRead()) {
    // Several face elements, not all with the 13 attributes: per-triangle arrays would not line up.
    s.warnings.push_back(name + ": the per-face attributes are present on only some face elements: ignored");
    faceAttrPresent[0] = false;
  }
  if (faceAttrPresent[0]) {
    io::SoupFaceAttributes A;
    const size_t nt = s.trianglesRead();
    A.albedo.resize(nt);
    A.specular.resize(nt);
    A.sggx.resize(nt);
    A.coverage.resize(nt);
    for (size_t t = 0; t < nt; ++t) {
      for (int c = 0; c < 3; ++c) {
        A.albedo[t][c] = faceAttr[c][t];
        A.specular[t][c] = faceAttr[3 + c][t];
      }
      for (int c = 0; c < 6; ++c) A.sggx[t][c] = faceAttr[6 + c][t];
      A.coverage[t] = faceAttr[12][t];
    }
    s.attributes = std::move(A);
  }
  return s;
}

io::MeshSoup readPlyFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open file", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return readPlySoup(ss.str(), path);
}

Mesh readPlyMesh(std::string_view bytes, const std::string& name) {
  io::MeshSoup s = readPlySoup(bytes, name);
  io::BuildOptions o;
  o.weld = false;
  io::BuildStats st;
  Interrupter intr;
  return io::buildMesh(s, o, st, intr);
}

}  // namespace lodgraph
