// Wavefront OBJ + MTL reader. Input stage of Loubet & Neyret 2017 (Sec. 4.2: per-triangle
// reflectance is retrieved from the input's textured materials). Format notes in obj_reader.hpp.
#include "io/obj_reader.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace lodgraph::io {

namespace fs = std::filesystem;

namespace {

std::string readWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open file", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError("cannot read file", path);
  return ss.str();
}

// Line iterator with continuation lines ("\\" at the end) and comments stripped.
struct LineReader {
  std::string_view data;
  size_t pos = 0;
  int line = 0;      // number of the first physical line of the current logical line
  int next = 1;
  std::string buf;
  bool get(std::string_view& out) {
    if (pos >= data.size()) return false;
    buf.clear();
    line = next;
    bool joined = false;
    std::string_view result;
    for (;;) {
      size_t e = data.find('\n', pos);
      std::string_view l = data.substr(pos, e == std::string_view::npos ? std::string_view::npos : e - pos);
      pos = e == std::string_view::npos ? data.size() : e + 1;
      ++next;
      if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
      if (!l.empty() && l.back() == '\\' && pos < data.size()) {
        buf.append(l.substr(0, l.size() - 1));
        buf.push_back(' ');
        joined = true;
        continue;
      }
      if (joined) {
        buf.append(l);
        result = buf;
      } else {
        result = l;
      }
      break;
    }
    size_t hash = result.find('#');
    if (hash != std::string_view::npos) result = result.substr(0, hash);
    out = result;
    return true;
  }
};

inline bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && isSpace(s.back())) s.remove_suffix(1);
  return s;
}

std::string_view nextToken(std::string_view& s) {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  size_t n = 0;
  while (n < s.size() && !isSpace(s[n])) ++n;
  std::string_view t = s.substr(0, n);
  s.remove_prefix(n);
  return t;
}

bool parseDouble(std::string_view t, double& v) {
  if (t.empty()) return false;
  if (t.front() == '+') t.remove_prefix(1);
  auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size() && std::isfinite(v);
}

bool parseInt(std::string_view t, long& v) {
  if (t.empty()) return false;
  if (t.front() == '+') t.remove_prefix(1);
  auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

std::string loc(const std::string& file, int line) { return file + ":" + std::to_string(line); }

}  // namespace

std::string resolveAssetPath(const std::string& dir, std::string name) {
  for (char& c : name)
    if (c == '\\') c = '/';
  while (name.rfind("./", 0) == 0) name.erase(0, 2);
  fs::path p(name);
  if (p.is_relative()) p = fs::path(dir) / p;
  p = fs::absolute(p).lexically_normal();
  return p.string();
}

void readMtl(const std::string& path, std::vector<Material>& out, std::vector<std::string>& warnings) {
  const std::string data = readWholeFile(path);
  const std::string dir = fs::absolute(fs::path(path)).parent_path().string();
  const std::string fname = fs::path(path).filename().string();
  LineReader lr{data};
  std::string_view l;
  Material* cur = nullptr;
  bool hasPr = false;
  double ns = -1, pr = 1;
  auto finish = [&]() {
    if (!cur) return;
    if (!cur->roughnessMap.path.empty()) cur->roughness = float(pr);  // perceptual factor × map
    else if (hasPr) cur->roughness = float(pr * pr);
    else if (ns >= 0) cur->roughness = float(std::sqrt(2.0 / (ns + 2.0)));
  };
  auto rgb = [&](std::string_view rest, int line) {
    Rgb c;
    std::string_view r = rest;
    std::string_view t0 = nextToken(r);
    if (t0 == "spectral" || t0 == "xyz")
      throw InputError("'" + std::string(t0) + "' colours are not supported", loc(path, line));
    double v[3];
    if (!parseDouble(t0, v[0])) throw InputError("expected a number", loc(path, line));
    int n = 1;
    for (; n < 3; ++n) {
      std::string_view t = nextToken(r);
      if (t.empty()) break;
      if (!parseDouble(t, v[n])) throw InputError("expected a number", loc(path, line));
    }
    if (n == 1) v[1] = v[2] = v[0];
    else if (n == 2) throw InputError("expected 1 or 3 numbers", loc(path, line));
    for (int i = 0; i < 3; ++i) c[i] = float(v[i]);
    return c;
  };
  auto scalar = [&](std::string_view rest, int line) {
    double v;
    std::string_view r = rest;
    if (!parseDouble(nextToken(r), v)) throw InputError("expected a number", loc(path, line));
    return v;
  };
  auto texture = [&](std::string_view rest, int line, const char* key) {
    // Skip options; the remainder (may contain spaces) is the file name.
    static const std::map<std::string, int> optArgs = {
        {"-blendu", 1}, {"-blendv", 1}, {"-boost", 1}, {"-mm", 2}, {"-o", 3}, {"-s", 3}, {"-t", 3},
        {"-texres", 1}, {"-clamp", 1}, {"-bm", 1}, {"-imfchan", 1}, {"-type", 1}, {"-cc", 1}};
    std::string_view r = trim(rest);
    for (;;) {
      std::string_view save = r;
      std::string_view t = nextToken(r);
      auto it = optArgs.find(std::string(t));
      if (t.empty() || t.front() != '-' || it == optArgs.end()) {
        r = save;
        break;
      }
      std::string opt(t);
      for (int i = 0; i < it->second; ++i) {
        std::string_view save2 = r;
        std::string_view a = nextToken(r);
        double dummy;
        // -o/-s/-t take 1..3 numbers.
        if (i > 0 && (opt == "-o" || opt == "-s" || opt == "-t") && !parseDouble(a, dummy)) {
          r = save2;
          break;
        }
        if (opt == "-clamp" && a == "on")
          warnings.push_back(loc(path, line) + ": " + key + " -clamp on is ignored (textures are sampled with periodic wrap)");
        if ((opt == "-o" || opt == "-s") && i == 0 && a != (opt == "-o" ? "0" : "1"))
          warnings.push_back(loc(path, line) + ": " + key + " " + opt + " (UV transform) is ignored");
      }
    }
    std::string name(trim(r));
    if (name.empty()) throw InputError(std::string(key) + ": missing file name", loc(path, line));
    TextureRef ref;
    ref.path = resolveAssetPath(dir, name);
    return ref;
  };
  while (lr.get(l)) {
    std::string_view rest = l;
    std::string_view key = nextToken(rest);
    if (key.empty()) continue;
    if (key == "newmtl") {
      finish();
      std::string name(trim(rest));
      if (name.empty()) throw InputError("newmtl without a name", loc(path, lr.line));
      out.emplace_back();
      cur = &out.back();
      cur->name = name;
      cur->location = fname + ":" + std::to_string(lr.line);
      hasPr = false;
      ns = -1;
      pr = 1;
      continue;
    }
    if (!cur) {
      warnings.push_back(loc(path, lr.line) + ": '" + std::string(key) + "' before any newmtl ignored");
      continue;
    }
    if (key == "Kd") cur->diffuse = rgb(rest, lr.line);
    else if (key == "Ks") cur->specular = rgb(rest, lr.line);
    else if (key == "Ns") ns = std::max(0.0, scalar(rest, lr.line));
    else if (key == "Pr") {
      pr = std::clamp(scalar(rest, lr.line), 0.0, 1.0);
      hasPr = true;
    } else if (key == "d") {
      std::string_view r2 = rest;
      std::string_view t = nextToken(r2);
      if (t == "-halo") t = nextToken(r2);
      double v;
      if (!parseDouble(t, v)) throw InputError("expected a number", loc(path, lr.line));
      cur->opacity = float(std::clamp(v, 0.0, 1.0));
    } else if (key == "Tr") cur->opacity = float(std::clamp(1.0 - scalar(rest, lr.line), 0.0, 1.0));
    else if (key == "map_Kd") cur->diffuseMap = texture(rest, lr.line, "map_Kd");
    else if (key == "map_Ks") cur->specularMap = texture(rest, lr.line, "map_Ks");
    else if (key == "map_Pr") {
      cur->roughnessMap = texture(rest, lr.line, "map_Pr");
    } else if (key == "map_d") cur->alphaMap = texture(rest, lr.line, "map_d");
    else if (key == "norm" || key == "map_Bump" || key == "map_bump" || key == "bump")
      cur->normalMap = texture(rest, lr.line, "norm");
    else if (key == "map_Ns" || key == "disp" || key == "decal" || key == "refl" || key == "map_Ka")
      warnings.push_back(loc(path, lr.line) + ": " + std::string(key) + " is not used");
    // Ka, Ke, Ni, illum, Tf, Pm, ... : not used by the reflectance model.
  }
  finish();
}

std::vector<std::string> objMaterialLibraries(const std::string& objPath) {
  std::vector<std::string> libs;
  std::ifstream in(objPath, std::ios::binary);
  if (!in) throw InputError("cannot open file", objPath);
  const std::string dir = fs::absolute(fs::path(objPath)).parent_path().string();
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("mtllib", 0) != 0 || line.size() < 7 || !isSpace(line[6])) continue;
    std::string_view rest = trim(std::string_view(line).substr(6));
    size_t hash = rest.find('#');
    if (hash != std::string_view::npos) rest = trim(rest.substr(0, hash));
    // The whole remainder if it names a file, else space-separated names.
    std::string whole = resolveAssetPath(dir, std::string(rest));
    std::error_code ec;  // non-throwing: a name too long for the OS is just not a file
    if (fs::exists(whole, ec)) {
      libs.push_back(whole);
      continue;
    }
    for (std::string_view t = nextToken(rest); !t.empty(); t = nextToken(rest))
      libs.push_back(resolveAssetPath(dir, std::string(t)));
  }
  return libs;
}

MeshSoup readObj(const std::string& path, Interrupter& intr) {
  const std::string data = readWholeFile(path);
  MeshSoup s;
  s.sourceName = path;
  const std::string dir = fs::absolute(fs::path(path)).parent_path().string();
  LineReader lr{data};
  std::string_view l;
  std::vector<std::string> usedNames;  // material names in first-use order
  std::map<std::string, int32_t> usedIndex;
  int32_t curMat = -1;
  std::vector<SoupCorner> poly;
  std::vector<std::string> libs;
  std::vector<int> libLines;
  size_t ignoredLines = 0, ignoredPoints = 0;
  size_t count = 0;
  while (lr.get(l)) {
    if ((++count & 65535) == 0) intr.checkpoint(0.8f * float(lr.pos) / float(data.size()));
    std::string_view rest = l;
    std::string_view key = nextToken(rest);
    if (key.empty()) continue;
    if (key == "v") {
      double x[3];
      for (int i = 0; i < 3; ++i) {
        std::string_view tok = nextToken(rest);
        if (!parseDouble(tok, x[i]))
          throw InputError(tok.empty() ? std::string("vertex needs 3 numbers")
                                       : "vertex coordinate '" + std::string(tok.substr(0, 40)) + "' is not a finite number",
                           loc(path, lr.line));
      }
      s.positions.emplace_back(x[0], x[1], x[2]);
    } else if (key == "vt") {
      double u, v = 0;
      if (!parseDouble(nextToken(rest), u)) throw InputError("texture coordinate needs a number", loc(path, lr.line));
      std::string_view t = nextToken(rest);
      if (!t.empty() && !parseDouble(t, v)) throw InputError("bad texture coordinate", loc(path, lr.line));
      s.uvs.emplace_back(float(u), float(v));
    } else if (key == "f" || key == "fo") {
      poly.clear();
      for (std::string_view t = nextToken(rest); !t.empty(); t = nextToken(rest)) {
        SoupCorner c;
        size_t s1 = t.find('/');
        long vi;
        if (!parseInt(t.substr(0, s1), vi) || vi == 0)
          throw InputError("bad face vertex '" + std::string(t) + "'", loc(path, lr.line));
        long np = long(s.positions.size());
        long pi = vi < 0 ? np + vi : vi - 1;
        if (pi < 0 || pi >= np)
          throw InputError("face vertex index " + std::to_string(vi) + " out of range (" + std::to_string(np) +
                               " vertices so far)", loc(path, lr.line));
        c.position = int32_t(pi);
        if (s1 != std::string_view::npos) {
          std::string_view r2 = t.substr(s1 + 1);
          size_t s2 = r2.find('/');
          std::string_view ts = r2.substr(0, s2);
          if (!ts.empty()) {
            long ti;
            if (!parseInt(ts, ti) || ti == 0)
              throw InputError("bad texture index in '" + std::string(t) + "'", loc(path, lr.line));
            long nu = long(s.uvs.size());
            long ui = ti < 0 ? nu + ti : ti - 1;
            if (ui < 0 || ui >= nu)
              throw InputError("texture coordinate index " + std::to_string(ti) + " out of range", loc(path, lr.line));
            c.uv = int32_t(ui);
          }
        }
        poly.push_back(c);
      }
      if (poly.size() < 3) throw InputError("face with fewer than 3 vertices", loc(path, lr.line));
      const int32_t src = int32_t(s.facesRead++);
      for (size_t k = 1; k + 1 < poly.size(); ++k) {
        s.corners.push_back(poly[0]);
        s.corners.push_back(poly[k]);
        s.corners.push_back(poly[k + 1]);
        s.triMaterial.push_back(curMat);
        s.triSource.push_back(src);
      }
    } else if (key == "usemtl") {
      std::string name(trim(rest));
      auto it = usedIndex.find(name);
      if (it == usedIndex.end()) {
        it = usedIndex.emplace(name, int32_t(usedNames.size())).first;
        usedNames.push_back(name);
      }
      curMat = it->second;
    } else if (key == "mtllib") {
      libLines.push_back(lr.line);
    } else if (key == "l") {
      ++ignoredLines;
    } else if (key == "p") {
      ++ignoredPoints;
    }
  }
  if (ignoredLines || ignoredPoints)
    s.warnings.push_back(path + ": ignored " + std::to_string(ignoredLines) + " line and " +
                         std::to_string(ignoredPoints) + " point elements");
  // Material libraries.
  std::vector<Material> lib;
  libs = objMaterialLibraries(path);
  for (size_t i = 0; i < libs.size(); ++i) {
    std::error_code ec;  // non-throwing (fuzzing: a 5000-character mtllib name threw filesystem_error)
    if (!fs::exists(libs[i], ec))
      throw InputError("material library '" + libs[i] + "' not found", loc(path, libLines.empty() ? 0 : libLines[std::min(i, libLines.size() - 1)]));
    readMtl(libs[i], lib, s.warnings);
    s.dependencies.push_back(libs[i]);
  }
  s.materialsDefined = lib.size();
  for (const std::string& name : usedNames) {
    const Material* found = nullptr;
    for (const auto& m : lib)
      if (m.name == name) found = &m;  // last definition wins
    if (found) {
      s.materials.push_back(*found);
    } else {
      Material m;
      m.name = name;
      m.location = fs::path(path).filename().string();
      s.materials.push_back(m);
      s.warnings.push_back(path + ": usemtl '" + name + "' is not defined in any material library (default material used)");
    }
  }
  return s;
}

}  // namespace lodgraph::io
