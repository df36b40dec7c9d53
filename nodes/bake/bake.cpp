// Per-triangle attribute baking: Loubet & Neyret 2017, Sec. 4.2 (per-triangle albedos and SGGX
// from texture sampling). Method, weights and conventions: see bake.hpp.
#include "bake/bake.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/texture.h>
#include <tbb/parallel_for.h>

#include "lodgraph/error.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph::bake {

namespace fs = std::filesystem;
using OpenMesh::Vec3d;

namespace {

constexpr int kPrepVersion = 1;

OIIO::TextureSystem* textureSystem() {
  // One private texture system for the process, intentionally never destroyed (avoids OIIO's
  // static-destruction order at exit). Prepared files are content-addressed, so cached tiles can
  // never be stale.
  static OIIO::TextureSystem* ts = [] {
    OIIO::TextureSystem* t = OIIO::TextureSystem::create(false);
    t->attribute("max_memory_MB", 1024.0f);
    t->attribute("autotile", 0);
    return t;
  }();
  return ts;
}

struct Prepared {
  std::string source;   // original file
  std::string txPath;   // prepared MIP-mapped EXR
  OIIO::TextureSystem::TextureHandle* handle = nullptr;
  int width = 0, height = 0, channels = 0;  // prepared channels
  bool hasAlpha = false;                    // colour texture with a premultiplied alpha channel
  std::string space, reason;
};

std::string cacheDir() {
  fs::path d = fs::temp_directory_path() / "lodgraph-texcache";
  fs::create_directories(d);
  return d.string();
}

// Reads, converts and MIP-maps one texture (or finds it prepared). kind Data keeps raw values.
Prepared prepare(const std::string& path, color::TextureKind kind, const color::ColorConfig& cfg,
                 const std::string& explicitSpace, const std::string& hint, const std::string& paramName,
                 const std::string& materialDesc, std::vector<std::string>& warnings) {
  Prepared p;
  p.source = path;
  OIIO::ImageSpec cfgHint;
  cfgHint.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &cfgHint);
  if (!in) {
    std::string e = OIIO::geterror();
    for (char& c : e)
      if (c == '\n') c = ' ';
    throw InputError("cannot read texture of material " + materialDesc + ": " + e, path);
  }
  const OIIO::ImageSpec spec = in->spec();
  in->close();
  const bool isFloat = spec.format.basetype == OIIO::TypeDesc::HALF || spec.format.basetype == OIIO::TypeDesc::FLOAT ||
                       spec.format.basetype == OIIO::TypeDesc::DOUBLE;
  color::SpaceChoice sc = color::chooseTextureSpace(cfg, path, kind, isFloat, explicitSpace, hint, warnings, paramName);
  p.space = sc.space;
  p.reason = sc.reason;
  const int nin = spec.nchannels;
  int nout;
  bool alpha = false;
  if (kind == color::TextureKind::Color) {
    alpha = nin == 2 || nin >= 4;
    nout = alpha ? 4 : 3;
  } else {
    nout = std::min(nin, 4);
  }
  p.width = spec.width;
  p.height = spec.height;
  p.channels = nout;
  p.hasAlpha = alpha;

  Hasher h;
  h.add(uint64_t(kPrepVersion)).add(hashFile(path)).add(uint64_t(kind == color::TextureKind::Color));
  h.add(p.space).add(cfg.cacheId);
  p.txPath = (fs::path(cacheDir()) / (h.digest().hex() + ".exr")).string();
  if (!fs::exists(p.txPath)) {
    OIIO::ImageBuf src(path, 0, 0, nullptr, &cfgHint);
    if (!src.read(0, 0, true, OIIO::TypeDesc::FLOAT)) {
      std::string e = src.geterror();
      for (char& c : e)
        if (c == '\n') c = ' ';
      throw InputError("cannot read texture of material " + materialDesc + ": " + e, path);
    }
    const size_t npx = size_t(spec.width) * spec.height;
    std::vector<float> raw(npx * nin);
    src.get_pixels(src.roi(), OIIO::TypeDesc::FLOAT, raw.data());
    std::vector<float> px(npx * nout);
    for (size_t i = 0; i < npx; ++i) {
      const float* r = &raw[i * nin];
      float* o = &px[i * nout];
      if (kind == color::TextureKind::Color) {
        if (nin <= 2) o[0] = o[1] = o[2] = r[0];
        else for (int c = 0; c < 3; ++c) o[c] = r[c];
        if (alpha) o[3] = nin == 2 ? r[1] : r[3];
      } else {
        for (int c = 0; c < nout; ++c) o[c] = r[c];
      }
    }
    if (kind == color::TextureKind::Color) {
      color::convertToSceneLinear(cfg, p.space, px.data(), npx, nout);
      if (alpha)
        for (size_t i = 0; i < npx; ++i)
          for (int c = 0; c < 3; ++c) px[i * 4 + c] *= px[i * 4 + 3];
    }
    OIIO::ImageSpec ls(spec.width, spec.height, nout, OIIO::TypeDesc::FLOAT);
    OIIO::ImageBuf lin(ls, px.data());
    OIIO::ImageSpec conf;
    conf.set_format(OIIO::TypeDesc::FLOAT);
    conf.tile_width = 64;
    conf.tile_height = 64;
    conf.attribute("wrapmodes", "periodic,periodic");
    conf.attribute("maketx:filtername", "box");
    conf.attribute("compression", "zip");
    const std::string tmp = p.txPath + ".tmp" + std::to_string(std::hash<std::thread::id>()(std::this_thread::get_id())) + ".exr";
    if (!OIIO::ImageBufAlgo::make_texture(OIIO::ImageBufAlgo::MakeTxTexture, lin, tmp, conf)) {
      std::string e = OIIO::geterror();
      throw ComputeError("cannot build the MIP-mapped texture for " + path + ": " + e);
    }
    std::error_code ec;
    fs::rename(tmp, p.txPath, ec);
    if (ec) throw ComputeError("cannot move prepared texture into the cache: " + ec.message(), p.txPath);
  }
  p.handle = textureSystem()->get_texture_handle(OIIO::ustring(p.txPath));
  if (!p.handle) throw ComputeError("OIIO cannot open the prepared texture", p.txPath);
  return p;
}

struct MatTex {
  const Prepared* diffuse = nullptr;
  const Prepared* specular = nullptr;
  const Prepared* rough = nullptr;
  const Prepared* alpha = nullptr;   // separate alpha map (nullptr when alphaFromDiffuse)
  const Prepared* normal = nullptr;
  bool alphaFromDiffuse = false;
  bool specFromDiffuse = false;
  double maxTexels = 0;  // largest width·height
  bool any() const { return diffuse || specular || rough || alpha || normal || alphaFromDiffuse; }
};

struct FaceOut {
  Rgb albedo, specular;
  Sggx sggx;
  float coverage;
  int samples;
};

inline void addS(double* S, const Vec3d& n, double a2, double w) {
  for (int i = 0; i < 3; ++i) S[i] += w * (n[i] * n[i] + a2 * (1.0 - n[i] * n[i]));
  S[3] += w * (1.0 - a2) * n[0] * n[1];
  S[4] += w * (1.0 - a2) * n[0] * n[2];
  S[5] += w * (1.0 - a2) * n[1] * n[2];
}

}  // namespace

int samplesForFootprint(double texels, const BakeOptions& opt) {
  const int nmin = std::max(1, int(std::ceil(std::sqrt(double(std::max(opt.minSamples, 1))) - 1e-9)));
  const int nmax = std::max(nmin, int(std::floor(std::sqrt(double(std::max(opt.maxSamples, 1))) + 1e-9)));
  const double want = std::max(0.0, texels * opt.samplesPerTexel);
  int n = int(std::ceil(std::sqrt(want) - 1e-9));
  n = std::clamp(n, nmin, nmax);
  return n * n;
}

std::vector<std::string> usedTextureFiles(const Mesh& m) {
  std::vector<bool> used(m.materials.size(), false);
  for (auto f : m.om.faces()) {
    int mi = m.om.property(m.material, f);
    if (mi >= 0 && size_t(mi) < used.size()) used[mi] = true;
  }
  std::set<std::string> files;
  for (size_t i = 0; i < m.materials.size(); ++i) {
    if (!used[i]) continue;
    const Material& mt = m.materials[i];
    for (const TextureRef* t : {&mt.diffuseMap, &mt.specularMap, &mt.roughnessMap, &mt.alphaMap, &mt.normalMap})
      if (!t->path.empty()) files.insert(t->path);
  }
  return {files.begin(), files.end()};
}

BakeResult bakeAttributes(const Mesh& in, const color::ColorConfig& cfg, const BakeOptions& opt, Interrupter& intr) {
  if (opt.minSamples < 1 || opt.maxSamples < opt.minSamples)
    throw ParamError("max_samples", "need 1 <= min_samples <= max_samples");
  BakeResult R;
  R.mesh = in;
  Mesh& m = R.mesh;
  m.colorSpace = cfg.sceneLinear;
  const size_t nf = m.om.n_faces();
  R.coverage.assign(nf, 1.f);

  // Which materials are used.
  std::vector<bool> used(m.materials.size(), false);
  for (auto f : m.om.faces()) {
    int mi = m.om.property(m.material, f);
    if (mi >= 0 && size_t(mi) < used.size()) used[mi] = true;
  }
  // Prepare every texture once per (path, kind, explicit space).
  std::map<std::tuple<std::string, int, std::string>, std::unique_ptr<Prepared>> prepared;
  std::vector<MatTex> mats(m.materials.size());
  for (size_t i = 0; i < m.materials.size(); ++i) {
    if (!used[i]) continue;
    const Material& mt = m.materials[i];
    const std::string desc = "'" + mt.name + "'" + (mt.location.empty() ? "" : " (" + mt.location + ")");
    auto get = [&](const TextureRef& t, color::TextureKind kind, const char* slot, const std::string& explicitSpace,
                   const std::string& paramName) -> const Prepared* {
      if (t.path.empty()) return nullptr;
      TextureReport rep;
      rep.path = t.path;
      rep.material = mt.name;
      rep.slot = slot;
      if (!fs::exists(t.path)) {
        if (opt.missing == MissingTexture::Error)
          throw InputError(std::string(slot) + " texture of material " + desc + " not found", t.path);
        R.warnings.push_back(t.path + ": " + slot + " texture of material " + desc +
                             " not found; using the material's constant factor (missing_texture=constant)");
        rep.missing = true;
        R.textures.push_back(rep);
        return nullptr;
      }
      auto key = std::make_tuple(t.path, int(kind), explicitSpace);
      auto it = prepared.find(key);
      if (it == prepared.end()) {
        auto p = std::make_unique<Prepared>(
            prepare(t.path, kind, cfg, explicitSpace, kind == color::TextureKind::Color ? t.colorSpace : "",
                    paramName, desc, R.warnings));
        it = prepared.emplace(key, std::move(p)).first;
      }
      const Prepared* p = it->second.get();
      rep.colorSpace = p->space.empty() ? "data" : p->space;
      rep.reason = p->reason;
      rep.width = p->width;
      rep.height = p->height;
      rep.channels = p->channels;
      R.textures.push_back(rep);
      return p;
    };
    MatTex& T = mats[i];
    T.diffuse = get(mt.diffuseMap, color::TextureKind::Color, "diffuse", opt.albedoColorSpace, "albedo_colorspace");
    if (!mt.specularMap.path.empty() && mt.specularMap.path == mt.diffuseMap.path &&
        opt.specularColorSpace == opt.albedoColorSpace && T.diffuse) {
      T.specFromDiffuse = true;
    } else {
      T.specular = get(mt.specularMap, color::TextureKind::Color, "specular", opt.specularColorSpace, "specular_colorspace");
    }
    T.rough = get(mt.roughnessMap, color::TextureKind::Data, "roughness", "", "");
    if (!mt.alphaMap.path.empty() && mt.alphaMap.path == mt.diffuseMap.path && T.diffuse && T.diffuse->hasAlpha) {
      T.alphaFromDiffuse = true;
    } else {
      T.alpha = get(mt.alphaMap, color::TextureKind::Data, "alpha", "", "");
    }
    T.normal = get(mt.normalMap, color::TextureKind::Data, "normal", "", "");
    for (const Prepared* p : {T.diffuse, T.specular, T.rough, T.alpha, T.normal})
      if (p) T.maxTexels = std::max(T.maxTexels, double(p->width) * p->height);
  }

  // Per-face work (independent per face: deterministic for any thread count).
  OIIO::TextureSystem* ts = textureSystem();
  const Material defaultMaterial;
  std::vector<FaceOut> out(nf);
  std::atomic<bool> failed{false};
  std::mutex errMutex;
  std::string firstError;
  const double eps = opt.sggxEpsilon;

  auto bakeFace = [&](size_t fi, OIIO::TextureSystem::Perthread* thr) {
    const auto fh = TriMesh::FaceHandle(int(fi));
    const int mi = m.om.property(m.material, fh);
    const bool hasMat = mi >= 0 && size_t(mi) < m.materials.size();
    const Material& mt = hasMat ? m.materials[mi] : defaultMaterial;
    static const MatTex kNone;
    const MatTex& T = hasMat ? mats[mi] : kNone;
    Vec3d p[3];
    OpenMesh::Vec2f uv[3];
    int k = 0;
    for (auto h : m.om.fh_range(fh)) {
      p[k] = m.om.point(m.om.to_vertex_handle(h));
      uv[k] = m.om.texcoord2D(h);
      ++k;
    }
    const Vec3d e1 = p[1] - p[0], e2 = p[2] - p[0];
    Vec3d n = OpenMesh::cross(e1, e2);
    const double nl = n.norm();
    n = nl > 0 ? n / nl : Vec3d(0, 0, 1);
    FaceOut& o = out[fi];
    const bool mask = mt.alphaCutoff >= 0;
    if (!T.any()) {
      for (int c = 0; c < 3; ++c) {
        o.albedo[c] = mt.diffuse[c];
        o.specular[c] = mt.specular[c];
      }
      const float cov = mask ? (mt.opacity >= mt.alphaCutoff ? 1.f : 0.f) : mt.opacity;
      o.coverage = cov;
      o.sggx = surfaceSggx(n, mt.roughness, eps);
      o.samples = 0;
      return;
    }
    const double du1 = uv[1][0] - uv[0][0], dv1 = uv[1][1] - uv[0][1];
    const double du2 = uv[2][0] - uv[0][0], dv2 = uv[2][1] - uv[0][1];
    const double uvArea = 0.5 * std::abs(du1 * dv2 - du2 * dv1);
    const int N = samplesForFootprint(uvArea * T.maxTexels, opt);
    const int ns = int(std::lround(std::sqrt(double(N))));
    // Tangent frame for the normal map.
    Vec3d Tg(0, 0, 0), Bg(0, 0, 0);
    bool frame = false;
    if (T.normal) {
      const double r = du1 * dv2 - du2 * dv1;
      if (r != 0 && nl > 0) {
        Vec3d t = (e1 * dv2 - e2 * dv1) / r;
        Vec3d b = (e2 * du1 - e1 * du2) / r;
        t -= n * OpenMesh::dot(n, t);
        if (t.norm() > 0) {
          t.normalize();
          Vec3d bb = OpenMesh::cross(n, t);
          if (OpenMesh::dot(bb, b) < 0) bb = -bb;
          Tg = t;
          Bg = bb;
          frame = true;
        }
      }
    }
    OIIO::TextureOpt to;
    to.swrap = to.twrap = OIIO::TextureOpt::WrapPeriodic;
    to.interpmode = OIIO::TextureOpt::InterpBilinear;
    to.mipmode = OIIO::TextureOpt::MipModeAniso;
    to.conservative_filter = false;
    const float inv = 1.f / float(ns);
    const float dsdx = float(du1) * inv, dtdx = -float(dv1) * inv;
    const float dsdy = float(du2) * inv, dtdy = -float(dv2) * inv;
    double sumW = 0, sumC[3] = {0, 0, 0}, sumSp[3] = {0, 0, 0}, sumS[6] = {0, 0, 0, 0, 0, 0};
    double rawC[3] = {0, 0, 0}, rawSp[3] = {0, 0, 0}, rawS[6] = {0, 0, 0, 0, 0, 0};
    auto look = [&](const Prepared* P, float s, float t, int nch, float* res) {
      if (!ts->texture(P->handle, thr, to, s, t, dsdx, dtdx, dsdy, dtdy, nch, res)) {
        if (!failed.exchange(true)) {
          std::lock_guard<std::mutex> l(errMutex);
          firstError = P->source + ": texture lookup failed: " + ts->geterror();
        }
        std::fill(res, res + nch, 0.f);
      }
    };
    auto sample = [&](double b1, double b2) {
      const float u = float(uv[0][0] + b1 * du1 + b2 * du2);
      const float v = float(uv[0][1] + b1 * dv1 + b2 * dv2);
      const float s = u, t = 1.f - v;
      float d[4] = {1, 1, 1, 1};
      double alpha = 1.0;
      bool haveAlpha = false;
      if (T.diffuse) {
        look(T.diffuse, s, t, T.diffuse->channels, d);
        if (T.diffuse->hasAlpha) {
          // Unpremultiply for the colour; alpha used only when the diffuse map is the alpha source.
          const float a = d[3];
          if (T.alphaFromDiffuse) {
            alpha = a;
            haveAlpha = true;
          }
          if (a > 1e-8f) for (int c = 0; c < 3; ++c) d[c] /= a;
          else d[0] = d[1] = d[2] = 0.f;
        }
      }
      if (T.alpha) {
        float a[4];
        look(T.alpha, s, t, T.alpha->channels, a);
        const int ch = T.alpha->channels == 4 ? 3 : T.alpha->channels == 2 ? 1 : 0;
        alpha = a[ch];
        haveAlpha = true;
      }
      double w = 1.0;
      if (haveAlpha || mt.opacity < 1.f) {
        const double av = alpha * mt.opacity;
        w = mask ? (av >= mt.alphaCutoff ? 1.0 : 0.0) : std::clamp(av, 0.0, 1.0);
      } else if (mask) {
        w = mt.opacity >= mt.alphaCutoff ? 1.0 : 0.0;
      }
      float sp[4] = {1, 1, 1, 1};
      if (T.specFromDiffuse) {
        for (int c = 0; c < 3; ++c) sp[c] = d[c];
      } else if (T.specular) {
        look(T.specular, s, t, T.specular->channels, sp);
        if (T.specular->hasAlpha) {
          if (sp[3] > 1e-8f) for (int c = 0; c < 3; ++c) sp[c] /= sp[3];
          else sp[0] = sp[1] = sp[2] = 0.f;
        }
      }
      double a2;
      if (T.rough) {
        float r[4];
        look(T.rough, s, t, T.rough->channels, r);
        const double pr = std::clamp(double(mt.roughness) * r[T.rough->channels >= 3 ? 1 : 0], 0.0, 1.0);
        a2 = pr * pr * pr * pr;  // α = pr², α² = pr⁴
      } else {
        a2 = double(mt.roughness) * mt.roughness;
      }
      Vec3d ns_ = n;
      if (frame) {
        float nm[4];
        look(T.normal, s, t, T.normal->channels, nm);
        const double x = 2.0 * nm[0] - 1.0, y = 2.0 * nm[1] - 1.0;
        const double z = T.normal->channels >= 3 ? 2.0 * nm[2] - 1.0 : std::sqrt(std::max(0.0, 1.0 - x * x - y * y));
        Vec3d q = Tg * x + Bg * y + n * z;
        const double ql = q.norm();
        if (ql > 0) ns_ = q / ql;
      }
      sumW += w;
      for (int c = 0; c < 3; ++c) {
        sumC[c] += w * d[c];
        sumSp[c] += w * sp[c];
        rawC[c] += d[c];
        rawSp[c] += sp[c];
      }
      addS(sumS, ns_, a2, w);
      addS(rawS, ns_, a2, 1.0);
    };
    for (int i = 0; i < ns; ++i)
      for (int j = 0; j < ns - i; ++j) {
        sample((i + 1.0 / 3.0) * inv, (j + 1.0 / 3.0) * inv);                       // upward
        if (i + j <= ns - 2) sample((i + 2.0 / 3.0) * inv, (j + 2.0 / 3.0) * inv);  // downward
      }
    const bool useW = sumW > 0;
    const double div = useW ? sumW : double(N);
    const double* C = useW ? sumC : rawC;
    const double* SP = useW ? sumSp : rawSp;
    const double* S = useW ? sumS : rawS;
    for (int c = 0; c < 3; ++c) {
      o.albedo[c] = float(mt.diffuse[c] * C[c] / div);
      o.specular[c] = float(mt.specular[c] * SP[c] / div);
    }
    for (int c = 0; c < 6; ++c) o.sggx[c] = float(S[c] / div + (c < 3 ? eps : 0.0));
    o.coverage = float(sumW / N);
    o.samples = N;
  };

  const size_t chunk = 16384;
  for (size_t begin = 0; begin < nf; begin += chunk) {
    intr.checkpoint(float(begin) / float(std::max<size_t>(nf, 1)));
    const size_t end = std::min(nf, begin + chunk);
    tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, 64), [&](const tbb::blocked_range<size_t>& r) {
      OIIO::TextureSystem::Perthread* thr = ts->get_perthread_info();
      for (size_t fi = r.begin(); fi != r.end(); ++fi) bakeFace(fi, thr);
    });
    if (failed) throw InputError(firstError);
  }
  intr.checkpoint(1.f);

  R.minFaceSamples = nf ? INT32_MAX : 0;
  for (size_t fi = 0; fi < nf; ++fi) {
    const auto fh = TriMesh::FaceHandle(int(fi));
    const FaceOut& o = out[fi];
    m.om.property(m.albedo, fh) = o.albedo;
    m.om.property(m.specular, fh) = o.specular;
    m.om.property(m.sggx, fh) = o.sggx;
    m.om.property(m.coverage, fh) = o.coverage;
    R.coverage[fi] = o.coverage;
    R.samples += uint64_t(o.samples);
    if (o.samples > 0) ++R.texturedFaces;
    R.minFaceSamples = std::min(R.minFaceSamples, o.samples);
    R.maxFaceSamples = std::max(R.maxFaceSamples, o.samples);
  }
  return R;
}

}  // namespace lodgraph::bake
