// Per-triangle attribute baking: Loubet & Neyret 2017, Sec. 4.2 (per-triangle albedos and SGGX
// from texture sampling). Method, weights and conventions: see bake.hpp.
#include "common/image_check.hpp"
#include "bake/bake.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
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

constexpr int kPrepVersion = 3;  // 2: normal maps prepared as second moments; 3: alpha kept only where used, associated-alpha files un-premultiplied
constexpr int kItemVersion = 5;        // bump when a face's baked values change for the same inputs (3: colour/SGGX items, 4: exact colour means, 5: unused colour-map alpha ignored)
constexpr size_t kItemFaces = 16384;   // faces per bake item (per-item cache granularity)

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
  Hash128 key;          // content key of the prepared texture (file bytes, kind, space, config)
};

std::string cacheDir() {
  fs::path d = fs::temp_directory_path() / "lodgraph-texcache";
  fs::create_directories(d);
  return d.string();
}

// Reads, converts and MIP-maps one texture (or finds it prepared). kind Data keeps raw values.
// normalMoments (normal maps): the prepared texture holds, per texel, the 6 second moments
// (xx, yy, zz, xy, xz, yz) of the texel's unit tangent-space normal v = normalize(2c − 1) (z = √(1−x²−y²)
// for 2-channel maps), so MIP filtering integrates E[v vᵀ] over a footprint exactly (linear), instead of
// averaging the encoded normals, which would lose their spread.
Prepared prepare(const std::string& path, color::TextureKind kind, const color::ColorConfig& cfg,
                 const std::string& explicitSpace, const std::string& hint, const std::string& paramName,
                 const std::string& materialDesc, std::vector<std::string>& warnings, bool normalMoments = false,
                 bool keepAlpha = false) {
  Prepared p;
  p.source = path;
  OIIO::ImageSpec cfgHint;
  cfgHint.attribute("oiio:UnassociatedAlpha", 1);
  io::checkImageFile(path);  // truncated / 0x0 PNGs: one located error, before libpng prints its own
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
    // The alpha channel is kept (and the colour premultiplied by it) only where it is the material's alpha: a
    // colour map whose alpha nothing uses is its RGB (alpha 0 texels keep their colour, no alpha weighting).
    alpha = keepAlpha && (nin == 2 || nin >= 4);
    nout = alpha ? 4 : 3;
  } else if (normalMoments) {
    nout = 6;
  } else {
    nout = std::min(nin, 4);
  }
  p.width = spec.width;
  p.height = spec.height;
  p.channels = nout;
  p.hasAlpha = alpha;

  Hasher h;
  const Hash128 sourceHash = hashFile(path);
  h.add(uint64_t(kPrepVersion)).add(sourceHash).add(uint64_t(kind == color::TextureKind::Color));
  h.add(uint64_t(normalMoments ? 1 : 0)).add(uint64_t(alpha ? 1 : 0));
  h.add(p.space).add(cfg.cacheId);
  p.key = h.digest();
  p.txPath = (fs::path(cacheDir()) / (p.key.hex() + ".exr")).string();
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
      } else if (normalMoments) {
        const double x = 2.0 * r[0] - 1.0, y = nin >= 2 ? 2.0 * r[1] - 1.0 : 0.0;
        double z = nin >= 3 ? 2.0 * r[2] - 1.0 : std::sqrt(std::max(0.0, 1.0 - x * x - y * y));
        double vx = x, vy = y, len = std::sqrt(x * x + y * y + z * z);
        if (len > 0) {
          vx /= len;
          vy /= len;
          z /= len;
        } else {
          vx = vy = 0;
          z = 1;
        }
        o[0] = float(vx * vx); o[1] = float(vy * vy); o[2] = float(z * z);
        o[3] = float(vx * vy); o[4] = float(vx * z); o[5] = float(vy * z);
      } else {
        for (int c = 0; c < nout; ++c) o[c] = r[c];
      }
    }
    if (kind == color::TextureKind::Color) {
      // Files that store associated (premultiplied) colour, such as OpenEXR, are read as stored (OIIO leaves
      // oiio:UnassociatedAlpha unset for them): back to straight colour before the colour conversion, which
      // applies to straight values, then premultiplied once below.
      if (alpha && !src.spec().get_int_attribute("oiio:UnassociatedAlpha", 0))
        for (size_t i = 0; i < npx; ++i) {
          const float a = px[i * 4 + 3];
          for (int c = 0; c < 3; ++c) px[i * 4 + c] = a > 0.f ? px[i * 4 + c] / a : 0.f;
        }
      color::convertToSceneLinear(cfg, p.space, px.data(), npx, nout);
      if (alpha)
        for (size_t i = 0; i < npx; ++i)
          for (int c = 0; c < 3; ++c) px[i * 4 + c] *= px[i * 4 + 3];
    }
    OIIO::ImageSpec ls(spec.width, spec.height, nout, OIIO::TypeDesc::FLOAT);
    if (normalMoments) {
      ls.alpha_channel = -1;  // six data channels, no alpha semantics
      ls.channelnames = {"m0", "m1", "m2", "m3", "m4", "m5"};  // EXR sorts channels by name: keep our order
    }
    OIIO::ImageBuf lin(ls, px.data());
    OIIO::ImageSpec conf;
    conf.set_format(OIIO::TypeDesc::FLOAT);
    conf.tile_width = 64;
    conf.tile_height = 64;
    conf.attribute("wrapmodes", "periodic,periodic");
    conf.attribute("maketx:filtername", "box");
    // Uncompressed: float texels barely compress (zip: 16.8 -> 11.0 MB for a 1k RGB texture with its MIP
    // chain) while deflate took 2.8x the whole write (0.70 vs 0.25 CPU-s) plus inflate on every tile load.
    // Lossless either way, so the texel values (and every baked value) are the same.
    conf.attribute("compression", "none");
    const std::string tmp = p.txPath + ".tmp" + std::to_string(std::hash<std::thread::id>()(std::this_thread::get_id())) + ".exr";
    if (!OIIO::ImageBufAlgo::make_texture(OIIO::ImageBufAlgo::MakeTxTexture, lin, tmp, conf)) {
      std::string e = OIIO::geterror();
      throw ComputeError("cannot build the MIP-mapped texture for " + path + ": " + e);
    }
    std::error_code ec;
    if (!(hashFile(path) == sourceHash)) {  // saved while being read: these texels are not those of the key
      fs::remove(tmp, ec);
      throw InputError("texture of material " + materialDesc + " changed while it was being read; run again", path);
    }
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
  int32_t samples;
};
static_assert(sizeof(FaceOut) == 56 && std::is_trivially_copyable_v<FaceOut>, "FaceOut is stored raw in bake items");

// The two parts of a face's values, cached as separate items (see "Items" in bake.hpp): the colour part
// reads the diffuse, specular and alpha maps; the SGGX part the roughness, normal and alpha maps (and the
// diffuse map when it is the alpha source). Their sums are independent accumulators over the same samples,
// so computing one part alone gives the same bytes as computing both.
enum BakePart { kColourPart = 1, kSggxPart = 2, kBothParts = 3 };
struct ColourOut {
  Rgb albedo, specular;
  float coverage;
  int32_t samples;
};
static_assert(sizeof(ColourOut) == 32 && std::is_trivially_copyable_v<ColourOut>, "ColourOut is stored raw in bake items");

// S += w · ((1 − α²) E[n nᵀ] + α² I)  (= w · E[S(n, α)], linear in the normal moments nn).
inline void addS(double* S, const double* nn, double a2, double w) {
  for (int i = 0; i < 3; ++i) S[i] += w * ((1.0 - a2) * nn[i] + a2);
  for (int i = 3; i < 6; ++i) S[i] += w * (1.0 - a2) * nn[i];
}

// ---- Exact colour means (materials whose colour samples all have the same weight) ----
// Level 0 of a prepared texture as its bilinear interpolant f (texel centres at integer x = s·W − 0.5,
// y = t·H − 0.5; periodic), with per texel row j the prefix sums of the row interpolant's integrals:
// prefix[(j·(W+1) + i)·nch + c] = ∫_0^i f(x, j) dx = Σ_{k < i} (t(k, j) + t(k+1, j)) / 2.
struct Level0 {
  int W = 0, H = 0, nch = 0;
  std::vector<float> texels;   // H rows of W texels, nch channels
  std::vector<double> prefix;  // see above
  static long wrap(long i, long n) {
    i %= n;
    return i < 0 ? i + n : i;
  }
  const float* at(long i, long j) const { return texels.data() + (size_t(wrap(j, H)) * size_t(W) + size_t(wrap(i, W))) * size_t(nch); }
  // out[c] = ∫_a^b f(x, j) dx for integers a, b (any order) and texel row j.
  void rowIntegral(long a, long b, long j, double* out) const {
    const double* P = prefix.data() + size_t(wrap(j, H)) * size_t(W + 1) * size_t(nch);
    const long ra = wrap(a, W), rb = wrap(b, W);
    const double periods = double((b - rb) / W - (a - ra) / W);
    for (int c = 0; c < nch; ++c) out[c] = periods * P[size_t(W) * nch + c] + P[size_t(rb) * nch + c] - P[size_t(ra) * nch + c];
  }
};

std::unique_ptr<Level0> loadLevel0(const Prepared& p) {
  auto L = std::make_unique<Level0>();
  auto in = OIIO::ImageInput::open(p.txPath);
  if (!in) throw ComputeError("cannot read the prepared texture: " + OIIO::geterror(), p.txPath);
  const OIIO::ImageSpec spec = in->spec();
  L->W = spec.width;
  L->H = spec.height;
  L->nch = spec.nchannels;
  if (L->W <= 0 || L->H <= 0 || L->nch != p.channels || L->nch > 6)
    throw ComputeError("prepared texture has an unexpected size or channel count", p.txPath);
  L->texels.resize(size_t(L->W) * L->H * L->nch);
  if (!in->read_image(0, 0, 0, L->nch, OIIO::TypeDesc::FLOAT, L->texels.data()))
    throw ComputeError("cannot read the prepared texture: " + in->geterror(), p.txPath);
  in->close();
  const int W = L->W, H = L->H, nch = L->nch;
  L->prefix.assign(size_t(W + 1) * H * nch, 0.0);
  for (int j = 0; j < H; ++j) {
    double* P = L->prefix.data() + size_t(j) * (W + 1) * nch;
    for (int i = 0; i < W; ++i) {
      const float* t0 = L->at(i, j);
      const float* t1 = L->at(i + 1, j);
      for (int c = 0; c < nch; ++c) P[size_t(i + 1) * nch + c] = P[size_t(i) * nch + c] + 0.5 * (double(t0[c]) + double(t1[c]));
    }
  }
  return L;
}

// Mean over the UV triangle (u, v per corner) of the level-0 bilinear interpolant f of each channel of L:
// the exact area average of the texture over the triangle's footprint (what the sub-triangle samples
// estimate). Green's theorem: ∬_T f dA = ∮_∂T F dy with F(x, y) = ∫_{x0}^x f(x', y) dx' (x0 = the
// triangle's leftmost cell). Each edge is split where it crosses a cell boundary; inside one cell F is the
// row prefix integrals (linear in y) plus a polynomial of degree 2 in x and 1 in y, so along a segment the
// integrand is a cubic in the edge parameter and Simpson's rule is exact. Cost: O(cell crossings of the
// edges) per face. Degenerate (zero-area) footprints: f at the centroid.
void exactMean(const Level0& L, const OpenMesh::Vec2f* uv, double* mean) {
  const int nch = L.nch;
  double X[3], Y[3];
  for (int k = 0; k < 3; ++k) {
    X[k] = double(uv[k][0]) * L.W - 0.5;
    Y[k] = (1.0 - double(uv[k][1])) * L.H - 0.5;
  }
  const double area = 0.5 * ((X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0]));  // signed
  if (!(std::abs(area) > 1e-12)) {
    const double cx = (X[0] + X[1] + X[2]) / 3.0, cy = (Y[0] + Y[1] + Y[2]) / 3.0;
    const long i = long(std::floor(cx)), j = long(std::floor(cy));
    const double fx = cx - double(i), fy = cy - double(j);
    const float *t00 = L.at(i, j), *t10 = L.at(i + 1, j), *t01 = L.at(i, j + 1), *t11 = L.at(i + 1, j + 1);
    for (int c = 0; c < nch; ++c)
      mean[c] = t00[c] * (1 - fx) * (1 - fy) + t10[c] * fx * (1 - fy) + t01[c] * (1 - fx) * fy + t11[c] * fx * fy;
    return;
  }
  // F's reference column i0 = the triangle's leftmost cell; per cell (i, j), F = (1 − fy)·lo + fy·hi with
  // lo = ∫_{i0}^{i} f(·, j) + ∫_i^x f(·, j) (row j's linear interpolant) and hi the same on row j + 1.
  // The walk keeps i, j and their wrapped values incrementally (no divisions per segment).
  const int W = L.W, H = L.H;
  const long i0 = long(std::floor(std::min({X[0], X[1], X[2]})));
  const long q0 = (i0 - Level0::wrap(i0, W)) / W, r0 = Level0::wrap(i0, W);
  const size_t rowStride = size_t(W + 1) * size_t(nch);
  double I[6] = {0, 0, 0, 0, 0, 0};
  for (int e = 0; e < 3; ++e) {
    const double px = X[e], py = Y[e], dx = X[(e + 1) % 3] - px, dy = Y[(e + 1) % 3] - py;
    if (dy == 0) continue;  // F dy = 0 along a horizontal edge
    // Parameters where the edge crosses x = integer (kx, stepping sx) and y = integer (ky, sy), in order.
    const long sx = dx > 0 ? 1 : -1, sy = dy > 0 ? 1 : -1;
    long kx = dx > 0 ? long(std::floor(px)) + 1 : long(std::ceil(px)) - 1;
    long ky = dy > 0 ? long(std::floor(py)) + 1 : long(std::ceil(py)) - 1;
    auto tAtX = [&](long k) { return dx == 0 ? 2.0 : (double(k) - px) / dx; };
    auto tAtY = [&](long k) { return (double(k) - py) / dy; };
    double tx = tAtX(kx), ty = tAtY(ky), ta = 0;
    // The cell of the first segment (the one containing the start of the edge, on the edge's side).
    long i = dx > 0 ? kx - 1 : dx < 0 ? kx : long(std::floor(px));
    long j = dy > 0 ? ky - 1 : ky;
    long wi = Level0::wrap(i, W), wj = Level0::wrap(j, H), qi = (i - wi) / W;
    double Fa[6], SA[6], SB[6];
    bool haveFa = false;
    const float *t00 = nullptr, *t10 = nullptr, *t01 = nullptr, *t11 = nullptr;
    auto evalF = [&](double t, double* F) __attribute__((always_inline)) {
      const double fx = px + t * dx - double(i), fy = py + t * dy - double(j), h = 0.5 * fx * fx;
      for (int c = 0; c < nch; ++c) {
        const double lo = SA[c] + double(t00[c]) * fx + (double(t10[c]) - t00[c]) * h;
        const double hi = SB[c] + double(t01[c]) * fx + (double(t11[c]) - t01[c]) * h;
        F[c] = lo + fy * (hi - lo);
      }
    };
    while (ta < 1) {
      const double tb = std::min({tx, ty, 1.0});
      if (tb > ta) {
        const long wi1 = wi + 1 == W ? 0 : wi + 1, wj1 = wj + 1 == H ? 0 : wj + 1;
        const float* row0 = L.texels.data() + size_t(wj) * size_t(W) * size_t(nch);
        const float* row1 = L.texels.data() + size_t(wj1) * size_t(W) * size_t(nch);
        t00 = row0 + size_t(wi) * nch;
        t10 = row0 + size_t(wi1) * nch;
        t01 = row1 + size_t(wi) * nch;
        t11 = row1 + size_t(wi1) * nch;
        const double* A0 = L.prefix.data() + size_t(wj) * rowStride;
        const double* A1 = L.prefix.data() + size_t(wj1) * rowStride;
        const double per = double(qi - q0);
        for (int c = 0; c < nch; ++c) {  // ∫_{i0}^{i} along texel rows j and j + 1
          SA[c] = per * A0[size_t(W) * nch + c] + A0[size_t(wi) * nch + c] - A0[size_t(r0) * nch + c];
          SB[c] = per * A1[size_t(W) * nch + c] + A1[size_t(wi) * nch + c] - A1[size_t(r0) * nch + c];
        }
        double Fm[6], Fb[6];
        if (!haveFa) evalF(ta, Fa);  // F is continuous: later segments start from the previous end value
        evalF(0.5 * (ta + tb), Fm);
        evalF(tb, Fb);
        const double w = (tb - ta) / 6.0 * dy;
        for (int c = 0; c < nch; ++c) {
          I[c] += w * (Fa[c] + 4 * Fm[c] + Fb[c]);
          Fa[c] = Fb[c];
        }
        haveFa = true;
      }
      ta = tb;
      if (tx <= tb) {
        tx = tAtX(kx += sx);
        i += sx;
        wi += sx;
        if (wi == W) {
          wi = 0;
          ++qi;
        } else if (wi < 0) {
          wi = W - 1;
          --qi;
        }
      }
      if (ty <= tb) {
        ty = tAtY(ky += sy);
        j += sy;
        wj += sy;
        if (wj == H) wj = 0;
        else if (wj < 0) wj = H - 1;
      }
    }
  }
  for (int c = 0; c < nch; ++c) mean[c] = I[c] / area;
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
  for (auto f : m.om().faces()) {
    int mi = m.material[f];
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

BakeResult bakeAttributes(const Mesh& in, const color::ColorConfig& cfg, const BakeOptions& opt, Interrupter& intr,
                          const ItemCache* cache) {
  if (opt.minSamples < 1 || opt.maxSamples < opt.minSamples)
    throw ParamError("max_samples", "need 1 <= min_samples <= max_samples");
  BakeResult R;
  R.mesh = in;
  Mesh& m = R.mesh;
  m.colorSpace = cfg.sceneLinear;
  const size_t nf = m.om().n_faces();
  R.coverage.assign(nf, 1.f);

  // Which materials are used.
  std::vector<bool> used(m.materials.size(), false);
  for (auto f : m.om().faces()) {
    int mi = m.material[f];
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
                   const std::string& paramName, bool normalMoments = false, bool keepAlpha = false) -> const Prepared* {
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
      auto key = std::make_tuple(t.path, int(kind) + (normalMoments ? 16 : 0) + (keepAlpha ? 32 : 0), explicitSpace);
      auto it = prepared.find(key);
      if (it == prepared.end()) {
        auto p = std::make_unique<Prepared>(
            prepare(t.path, kind, cfg, explicitSpace, kind == color::TextureKind::Color ? t.colorSpace : "",
                    paramName, desc, R.warnings, normalMoments, keepAlpha));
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
    // The diffuse map as the alpha map (glTF MASK / BLEND, or an MTL map_d naming the map_Kd file): its alpha
    // channel is the material's alpha; if it has none the material is opaque (as alpha::AlphaMaps).
    const bool alphaIsDiffuse = !mt.alphaMap.path.empty() && mt.alphaMap.path == mt.diffuseMap.path;
    T.diffuse = get(mt.diffuseMap, color::TextureKind::Color, "diffuse", opt.albedoColorSpace, "albedo_colorspace",
                    false, alphaIsDiffuse);
    if (!mt.specularMap.path.empty() && mt.specularMap.path == mt.diffuseMap.path &&
        opt.specularColorSpace == opt.albedoColorSpace && T.diffuse) {
      T.specFromDiffuse = true;
    } else {
      T.specular = get(mt.specularMap, color::TextureKind::Color, "specular", opt.specularColorSpace, "specular_colorspace");
    }
    T.rough = get(mt.roughnessMap, color::TextureKind::Data, "roughness", "", "");
    if (alphaIsDiffuse) {
      T.alphaFromDiffuse = T.diffuse && T.diffuse->hasAlpha;
    } else {
      T.alpha = get(mt.alphaMap, color::TextureKind::Data, "alpha", "", "");
    }
    T.normal = get(mt.normalMap, color::TextureKind::Data, "normal", "", "", true);
    for (const Prepared* p : {T.diffuse, T.specular, T.rough, T.alpha, T.normal})
      if (p) T.maxTexels = std::max(T.maxTexels, double(p->width) * p->height);
  }

  // Per-face work (independent per face: deterministic for any thread count).
  OIIO::TextureSystem* ts = textureSystem();
  const Material defaultMaterial;
  std::atomic<bool> failed{false};
  std::mutex errMutex;
  std::string firstError;
  const double eps = opt.sggxEpsilon;

  auto bakeSampled = [&](size_t fi, OIIO::TextureSystem::Perthread* thr, int part) -> FaceOut {
    const auto fh = TriMesh::FaceHandle(int(fi));
    const int mi = m.material[fh];
    const bool hasMat = mi >= 0 && size_t(mi) < m.materials.size();
    const Material& mt = hasMat ? m.materials[mi] : defaultMaterial;
    static const MatTex kNone;
    const MatTex& T = hasMat ? mats[mi] : kNone;
    Vec3d p[3];
    OpenMesh::Vec2f uv[3];
    int k = 0;
    for (auto h : m.om().fh_range(fh)) {
      p[k] = m.om().point(m.om().to_vertex_handle(h));
      uv[k] = m.om().texcoord2D(h);
      ++k;
    }
    const Vec3d e1 = p[1] - p[0], e2 = p[2] - p[0];
    Vec3d n = OpenMesh::cross(e1, e2);
    const double nl = n.norm();
    n = nl > 0 ? n / nl : Vec3d(0, 0, 1);
    FaceOut o;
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
      return o;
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
    // Samples are processed in chunks: positions first, then each texture's lookups for the whole chunk
    // (consecutive lookups in one texture keep OIIO's per-thread tile microcache warm instead of
    // alternating files every lookup), then the accumulation in sample order. Every lookup is a pure
    // function of its arguments, so the values and their summation order are those of sample-by-sample
    // evaluation: the result is the same bytes.
    constexpr int kChunk = 64;
    float cs[kChunk], ct[kChunk];
    float dres[kChunk * 4], ares[kChunk * 4], spres[kChunk * 4], rres[kChunk * 4], mres[kChunk * 6];
    int cn = 0;
    auto accumulate = [&](int q) {
      float* d = dres + 4 * q;
      double alpha = 1.0;
      bool haveAlpha = false;
      if (T.diffuse && T.diffuse->hasAlpha) {
        // Unpremultiply for the colour; alpha used only when the diffuse map is the alpha source.
        const float a = d[3];
        if (T.alphaFromDiffuse) {
          alpha = a;
          haveAlpha = true;
        }
        if (a > 1e-8f) for (int c = 0; c < 3; ++c) d[c] /= a;
        else d[0] = d[1] = d[2] = 0.f;
      }
      if (T.alpha) {
        const float* a = ares + 4 * q;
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
      float* sp = spres + 4 * q;
      if (T.specFromDiffuse) {
        for (int c = 0; c < 3; ++c) sp[c] = d[c];
      } else if (T.specular && T.specular->hasAlpha) {
        if (sp[3] > 1e-8f) for (int c = 0; c < 3; ++c) sp[c] /= sp[3];
        else sp[0] = sp[1] = sp[2] = 0.f;
      }
      sumW += w;
      if (part & kColourPart)
        for (int c = 0; c < 3; ++c) {
          sumC[c] += w * d[c];
          sumSp[c] += w * sp[c];
          rawC[c] += d[c];
          rawSp[c] += sp[c];
        }
      if (!(part & kSggxPart)) return;
      double a2;
      if (T.rough) {
        const float* r = rres + 4 * q;
        const double pr = std::clamp(double(mt.roughness) * r[T.rough->channels >= 3 ? 1 : 0], 0.0, 1.0);
        a2 = pr * pr * pr * pr;  // α = pr², α² = pr⁴
      } else {
        a2 = double(mt.roughness) * mt.roughness;
      }
      // Normal distribution of the sample's footprint: E[n nᵀ] in world space (6 coefficients, SGGX order).
      double nn[6];
      if (frame) {
        // Filtered tangent-space moments E[v vᵀ], rotated by M = [T B n]: E[(Mv)(Mv)ᵀ] = M E[v vᵀ] Mᵀ.
        const float* mo = mres + 6 * q;
        const double E[3][3] = {{mo[0], mo[3], mo[4]}, {mo[3], mo[1], mo[5]}, {mo[4], mo[5], mo[2]}};
        const Vec3d* M[3] = {&Tg, &Bg, &n};
        auto entry = [&](int r, int c) {
          double acc = 0;
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) acc += (*M[a])[r] * E[a][b] * (*M[b])[c];
          return acc;
        };
        nn[0] = entry(0, 0); nn[1] = entry(1, 1); nn[2] = entry(2, 2);
        nn[3] = entry(0, 1); nn[4] = entry(0, 2); nn[5] = entry(1, 2);
      } else {
        nn[0] = n[0] * n[0]; nn[1] = n[1] * n[1]; nn[2] = n[2] * n[2];
        nn[3] = n[0] * n[1]; nn[4] = n[0] * n[2]; nn[5] = n[1] * n[2];
      }
      addS(sumS, nn, a2, w);
      addS(rawS, nn, a2, 1.0);
    };
    auto flush = [&]() {
      std::fill(dres, dres + 4 * cn, 1.f);
      std::fill(spres, spres + 4 * cn, 1.f);
      // Only the lookups the requested parts read (the weights w need the alpha source in both).
      if (T.diffuse && ((part & kColourPart) || T.alphaFromDiffuse))
        for (int q = 0; q < cn; ++q) look(T.diffuse, cs[q], ct[q], T.diffuse->channels, dres + 4 * q);
      if (T.alpha)
        for (int q = 0; q < cn; ++q) look(T.alpha, cs[q], ct[q], T.alpha->channels, ares + 4 * q);
      if ((part & kColourPart) && !T.specFromDiffuse && T.specular)
        for (int q = 0; q < cn; ++q) look(T.specular, cs[q], ct[q], T.specular->channels, spres + 4 * q);
      if ((part & kSggxPart) && T.rough)
        for (int q = 0; q < cn; ++q) look(T.rough, cs[q], ct[q], T.rough->channels, rres + 4 * q);
      if ((part & kSggxPart) && frame)
        for (int q = 0; q < cn; ++q) look(T.normal, cs[q], ct[q], 6, mres + 6 * q);
      for (int q = 0; q < cn; ++q) accumulate(q);
      cn = 0;
    };
    auto sample = [&](double b1, double b2) {
      const float u = float(uv[0][0] + b1 * du1 + b2 * du2);
      const float v = float(uv[0][1] + b1 * dv1 + b2 * dv2);
      cs[cn] = u;
      ct[cn] = 1.f - v;
      if (++cn == kChunk) flush();
    };
    for (int i = 0; i < ns; ++i)
      for (int j = 0; j < ns - i; ++j) {
        sample((i + 1.0 / 3.0) * inv, (j + 1.0 / 3.0) * inv);                       // upward
        if (i + j <= ns - 2) sample((i + 2.0 / 3.0) * inv, (j + 2.0 / 3.0) * inv);  // downward
      }
    flush();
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
    return o;
  };

  // Colour part of a material whose samples all weigh the same (no alpha source, no colour texture with
  // alpha: w_s = w): albedo = Kd · (area mean of the diffuse map), specular = Ks · (area mean of the specular
  // map), coverage = w, with the area means exact (exactMean over level 0) instead of sampled. The SGGX part
  // (roughness / normal-map lookups, weighted by the same w) stays sampled.
  std::vector<uint8_t> exactColour(m.materials.size(), 0);
  for (size_t i = 0; i < m.materials.size(); ++i) {
    const MatTex& T = mats[i];
    exactColour[i] = T.any() && !T.alpha && !T.alphaFromDiffuse && (!T.diffuse || !T.diffuse->hasAlpha) &&
                     (T.specFromDiffuse || !T.specular || !T.specular->hasAlpha) && (T.diffuse || T.specular);
  }
  std::map<const Prepared*, std::unique_ptr<Level0>> level0;
  auto level0Of = [&](const Prepared* p) -> const Level0* {
    if (!p) return nullptr;
    auto it = level0.find(p);
    if (it == level0.end()) it = level0.emplace(p, loadLevel0(*p)).first;
    return it->second.get();
  };
  std::vector<std::array<const Level0*, 2>> exactTex(m.materials.size(), {nullptr, nullptr});  // diffuse, specular
  auto prepareExact = [&](size_t mi) {  // serial: before the faces of material mi are baked
    if (!exactColour[mi] || exactTex[mi][0] || exactTex[mi][1]) return;
    exactTex[mi] = {level0Of(mats[mi].diffuse), level0Of(mats[mi].specular)};
  };
  auto bakeFace = [&](size_t fi, OIIO::TextureSystem::Perthread* thr, int part) -> FaceOut {
    const auto fh = TriMesh::FaceHandle(int(fi));
    const int mi = m.material[fh];
    if (!(part & kColourPart) || mi < 0 || size_t(mi) >= m.materials.size() || !exactColour[size_t(mi)])
      return bakeSampled(fi, thr, part);
    const Material& mt = m.materials[size_t(mi)];
    const MatTex& T = mats[size_t(mi)];
    OpenMesh::Vec2f uv[3];
    int k = 0;
    for (auto h : m.om().fh_range(fh)) uv[k++] = m.om().texcoord2D(h);
    // The exact means walk the cells along the edges: footprints beyond 65536 texels per axis (or
    // non-finite UVs) keep the sampled path, whose cost does not grow with the footprint.
    for (const Level0* X : exactTex[size_t(mi)]) {
      if (!X) continue;
      float lo[2] = {uv[0][0], uv[0][1]}, hi[2] = {uv[0][0], uv[0][1]};
      bool ok = true;
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 2; ++a) {
          ok = ok && std::isfinite(uv[c][a]) && std::abs(uv[c][a]) < 1e5f;
          lo[a] = std::min(lo[a], uv[c][a]);
          hi[a] = std::max(hi[a], uv[c][a]);
        }
      if (!ok || double(hi[0] - lo[0]) * X->W > 65536.0 || double(hi[1] - lo[1]) * X->H > 65536.0)
        return bakeSampled(fi, thr, part);
    }
    FaceOut o{};
    if (part & kSggxPart) {
      o = bakeSampled(fi, thr, kSggxPart);
    } else {  // the sample count, as the sampled path computes it
      const double du1 = uv[1][0] - uv[0][0], dv1 = uv[1][1] - uv[0][1];
      const double du2 = uv[2][0] - uv[0][0], dv2 = uv[2][1] - uv[0][1];
      o.samples = samplesForFootprint(0.5 * std::abs(du1 * dv2 - du2 * dv1) * T.maxTexels, opt);
    }
    double d[6] = {1, 1, 1, 1, 1, 1}, sp[6] = {1, 1, 1, 1, 1, 1};
    const auto& X = exactTex[size_t(mi)];
    if (X[0]) exactMean(*X[0], uv, d);
    if (T.specFromDiffuse) std::copy(d, d + 3, sp);
    else if (X[1]) exactMean(*X[1], uv, sp);
    const bool mask = mt.alphaCutoff >= 0;
    double w = 1.0;
    if (mt.opacity < 1.f) w = mask ? (double(mt.opacity) >= mt.alphaCutoff ? 1.0 : 0.0) : std::clamp(double(mt.opacity), 0.0, 1.0);
    else if (mask) w = mt.opacity >= mt.alphaCutoff ? 1.0 : 0.0;
    for (int c = 0; c < 3; ++c) {
      o.albedo[c] = float(mt.diffuse[c] * d[c]);  // prepared colour textures have 3 or 4 channels
      o.specular[c] = float(mt.specular[c] * sp[c]);
    }
    o.coverage = float(w);
    return o;
  };

  // Faces are baked in items: blocks of up to kItemFaces faces of one material, in face order. Each
  // item's key hashes everything its values depend on (bake version, options, working space and config,
  // the material's definition, the content key of each texture it reads, and its faces' positions and
  // UVs in the order they are read), so with a per-item cache an edit of one texture re-bakes only the
  // faces of the materials that read it. Items are independent, and so are the faces inside one:
  // cached and computed items are the same bytes, for any thread count.
  std::vector<std::vector<int>> byMaterial(m.materials.size() + 1);  // [0]: faces without a material
  for (size_t fi = 0; fi < nf; ++fi) {
    const int mi = m.material[TriMesh::FaceHandle(int(fi))];
    byMaterial[(mi >= 0 && size_t(mi) < m.materials.size()) ? size_t(mi) + 1 : 0].push_back(int(fi));
  }
  Hash128 baseKey;
  {
    Hasher h;
    h.add(std::string_view("lodgraph-bake-item")).add(uint64_t(kItemVersion)).add(uint64_t(kPrepVersion));
    h.add(int64_t(opt.minSamples)).add(int64_t(opt.maxSamples)).add(opt.samplesPerTexel).add(opt.sggxEpsilon);
    h.add(opt.albedoColorSpace).add(opt.specularColorSpace).add(uint64_t(opt.missing == MissingTexture::Constant));
    h.add(cfg.sceneLinear).add(cfg.cacheId);
    baseKey = h.digest();
  }
  auto materialKey = [&](size_t slot, int part) {
    Hasher h;
    h.add(baseKey).add(uint64_t(part));
    if (slot == 0) {
      h.add(std::string_view("default material"));
      return h.digest();
    }
    const Material& mt = m.materials[slot - 1];
    const MatTex& T = mats[slot - 1];
    h.addRaw(mt.diffuse.data(), sizeof(Rgb)).addRaw(mt.specular.data(), sizeof(Rgb));
    h.add(double(mt.roughness)).add(double(mt.opacity)).add(double(mt.alphaCutoff));
    // Both parts: the sample count (from the largest texture of the material) and the constant/textured path.
    h.add(T.maxTexels).add(uint64_t(T.any()));
    auto tex = [&](const Prepared* p) {
      if (p) h.add(uint64_t(1)).add(p->key);
      else h.add(uint64_t(0));
    };
    if (part == kColourPart) {
      for (const Prepared* p : {T.diffuse, T.specular, T.alpha}) tex(p);
    } else {
      for (const Prepared* p : {T.rough, T.alpha, T.normal}) tex(p);
      tex(T.alphaFromDiffuse ? T.diffuse : nullptr);
    }
    h.add(uint64_t(T.alphaFromDiffuse)).add(uint64_t(T.specFromDiffuse));
    return h.digest();
  };

  std::vector<FaceOut> out(nf);
  const size_t total = std::max<size_t>(nf, 1);
  size_t done = 0;
  for (size_t slot = 0; slot < byMaterial.size(); ++slot) {
    const std::vector<int>& faces = byMaterial[slot];
    if (faces.empty()) continue;
    const Hash128 colourKey = materialKey(slot, kColourPart), sggxKey = materialKey(slot, kSggxPart);
    for (size_t b0 = 0; b0 < faces.size(); b0 += kItemFaces) {
      intr.checkpoint(float(double(done) / double(total)));
      const size_t b1 = std::min(faces.size(), b0 + kItemFaces);
      const size_t count = b1 - b0;
      auto run = [&](int part) {
        if ((part & kColourPart) && slot > 0) prepareExact(slot - 1);
        std::vector<FaceOut> block(count);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 64), [&](const tbb::blocked_range<size_t>& r) {
          OIIO::TextureSystem::Perthread* thr = ts->get_perthread_info();
          for (size_t i = r.begin(); i != r.end(); ++i) block[i] = bakeFace(size_t(faces[b0 + i]), thr, part);
        });
        if (failed) throw InputError(firstError);
        ++R.itemsBaked;
        return block;
      };
      auto packColour = [&](const std::vector<FaceOut>& block) {
        std::vector<uint8_t> bytes(count * sizeof(ColourOut));
        for (size_t i = 0; i < count; ++i) {
          const ColourOut c{block[i].albedo, block[i].specular, block[i].coverage, block[i].samples};
          std::memcpy(bytes.data() + i * sizeof(ColourOut), &c, sizeof c);
        }
        return bytes;
      };
      auto packSggx = [&](const std::vector<FaceOut>& block) {
        std::vector<uint8_t> bytes(count * sizeof(Sggx));
        for (size_t i = 0; i < count; ++i) std::memcpy(bytes.data() + i * sizeof(Sggx), block[i].sggx.data(), sizeof(Sggx));
        return bytes;
      };
      // SGGX item first: when it misses, both parts are computed in one pass and the colour bytes kept for
      // the colour item; when it hits (e.g. after a colour-texture edit), only the colour lookups run.
      std::vector<uint8_t> sggxBytes, colourBytes, stash;
      bool stashed = false;
      auto makeSggx = [&]() {
        const std::vector<FaceOut> block = run(kBothParts);
        stash = packColour(block);
        stashed = true;
        return packSggx(block);
      };
      auto makeColour = [&]() {
        if (stashed) return stash;
        return packColour(run(kColourPart));
      };
      if (cache) {
        Hasher g;
        for (size_t i = b0; i < b1; ++i) {
          const auto fh = TriMesh::FaceHandle(faces[i]);
          for (auto he : m.om().fh_range(fh)) {
            const Vec3d& q = m.om().point(m.om().to_vertex_handle(he));
            const OpenMesh::Vec2f& t = m.om().texcoord2D(he);
            g.addRaw(q.data(), sizeof(double) * 3).addRaw(t.data(), sizeof(float) * 2);
          }
        }
        const Hash128 geometry = g.digest();
        Hasher hs, hc;
        hs.add(sggxKey).add(uint64_t(count)).add(geometry);
        hc.add(colourKey).add(uint64_t(count)).add(geometry);
        sggxBytes = (*cache)(hs.digest(), makeSggx);
        colourBytes = (*cache)(hc.digest(), makeColour);
      } else {
        sggxBytes = makeSggx();
        colourBytes = makeColour();
      }
      if (sggxBytes.size() != count * sizeof(Sggx) || colourBytes.size() != count * sizeof(ColourOut))
        throw ComputeError("bake item of material slot " + std::to_string(slot) + " has " + std::to_string(sggxBytes.size()) +
                           " + " + std::to_string(colourBytes.size()) + " bytes, expected " + std::to_string(count * sizeof(Sggx)) +
                           " + " + std::to_string(count * sizeof(ColourOut)));
      for (size_t i = 0; i < count; ++i) {
        FaceOut& o = out[size_t(faces[b0 + i])];
        ColourOut c;
        std::memcpy(&c, colourBytes.data() + i * sizeof(ColourOut), sizeof c);
        o.albedo = c.albedo;
        o.specular = c.specular;
        o.coverage = c.coverage;
        o.samples = c.samples;
        std::memcpy(o.sggx.data(), sggxBytes.data() + i * sizeof(Sggx), sizeof(Sggx));
      }
      ++R.items;
      done += count;
    }
  }
  intr.checkpoint(1.f);

  R.minFaceSamples = nf ? INT32_MAX : 0;
  for (size_t fi = 0; fi < nf; ++fi) {
    const auto fh = TriMesh::FaceHandle(int(fi));
    const FaceOut& o = out[fi];
    m.albedo[fh] = o.albedo;
    m.specular[fh] = o.specular;
    m.sggx[fh] = o.sggx;
    m.coverage[fh] = o.coverage;
    R.coverage[fi] = o.coverage;
    R.samples += uint64_t(o.samples);
    if (o.samples > 0) ++R.texturedFaces;
    R.minFaceSamples = std::min(R.minFaceSamples, o.samples);
    R.maxFaceSamples = std::max(R.maxFaceSamples, o.samples);
  }
  return R;
}

}  // namespace lodgraph::bake
