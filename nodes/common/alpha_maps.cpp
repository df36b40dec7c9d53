// Alpha-map lookups shared by the renderer (Loubet & Neyret 2017, Sec. 6.3 / Fig. 12) and the
// voxelizer's texture alpha test (Sec. 5.2). Rules: alpha_maps.hpp.
#include "common/alpha_maps.hpp"

#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include <OpenImageIO/imageio.h>

#include "lodgraph/error.hpp"

namespace lodgraph::alpha {

OIIO::TextureSystem* textureSystem() {
  static OIIO::TextureSystem* ts = [] {
    OIIO::TextureSystem* t = OIIO::TextureSystem::create(false);  // intentionally never destroyed
    t->attribute("max_memory_MB", 512.0f);
    t->attribute("autotile", 0);
    t->attribute("automip", 0);
    return t;
  }();
  return ts;
}

std::vector<bool> usedMaterials(const Mesh& m) {
  std::vector<bool> used(m.materials.size(), false);
  for (auto f : m.om().faces()) {
    int mi = m.material[f];
    if (mi >= 0 && size_t(mi) < used.size()) used[mi] = true;
  }
  return used;
}

std::vector<std::string> alphaTextureFiles(const Mesh& m) {
  const std::vector<bool> used = usedMaterials(m);
  std::set<std::string> s;
  for (size_t i = 0; i < m.materials.size(); ++i)
    if (used[i] && !m.materials[i].alphaMap.path.empty()) s.insert(m.materials[i].alphaMap.path);
  return {s.begin(), s.end()};
}

namespace {
std::string oneLine(std::string e) {
  for (char& c : e)
    if (c == '\n') c = ' ';
  return e;
}
}  // namespace

Hash128 alphaChannelHash(const std::string& path) {
  static std::mutex mu;
  static std::map<std::string, std::pair<Hash128, Hash128>> memo;  // path -> (file bytes, alpha channel)
  const Hash128 fileHash = hashFile(path);                         // InputError naming the file
  {
    std::lock_guard<std::mutex> l(mu);
    auto it = memo.find(path);
    if (it != memo.end() && it->second.first == fileHash) return it->second.second;
  }
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError("cannot read alpha texture: " + oneLine(OIIO::geterror()), path);
  const OIIO::ImageSpec spec = in->spec();
  if (spec.nchannels < 1 || spec.width < 1 || spec.height < 1) throw InputError("alpha texture has no pixels", path);
  const int ch = alphaChannel(spec.nchannels);
  std::vector<float> px(size_t(spec.width) * size_t(spec.height) * size_t(std::max(1, spec.depth)));
  if (!in->read_image(0, 0, ch, ch + 1, OIIO::TypeDesc::FLOAT, px.data()))
    throw InputError("cannot decode alpha texture: " + oneLine(in->geterror()), path);
  Hasher h;
  h.add(std::string_view("lodgraph-alpha-channel-v1"));
  h.add(uint64_t(spec.width)).add(uint64_t(spec.height)).add(uint64_t(std::max(1, spec.depth))).add(uint64_t(ch));
  h.addRaw(px.data(), px.size() * sizeof(float));
  const Hash128 a = h.digest();
  std::lock_guard<std::mutex> l(mu);
  memo[path] = {fileHash, a};
  return a;
}

namespace {
// The texture system keeps a file's tiles for the whole process and only notices edits by modification
// time (seconds): a file whose bytes changed since this process last opened it is invalidated, so a
// long-lived process (tests, a host application) never looks up stale alpha.
void reloadIfChanged(const std::string& path) {
  static std::mutex mu;
  static std::map<std::string, Hash128> seen;
  const Hash128 h = hashFile(path);
  std::lock_guard<std::mutex> l(mu);
  auto it = seen.find(path);
  if (it != seen.end() && !(it->second == h)) textureSystem()->invalidate(OIIO::ustring(path), true);
  seen[path] = h;
}
}  // namespace

AlphaMaps::AlphaMaps(const Mesh& m) {
  matMap_.assign(m.materials.size(), -1);
  const std::vector<bool> used = usedMaterials(m);
  auto* ts = textureSystem();
  for (size_t i = 0; i < m.materials.size(); ++i) {
    const Material& mt = m.materials[i];
    if (!used[i] || mt.alphaMap.path.empty()) continue;
    const std::string& p = mt.alphaMap.path;
    if (!std::filesystem::exists(p))
      throw InputError("alpha texture of material '" + mt.name + "'" + (mt.location.empty() ? "" : " (" + mt.location + ")") +
                           " not found",
                       p);
    int found = -1;
    for (size_t k = 0; k < maps_.size(); ++k)
      if (maps_[k].path == p) found = int(k);
    if (found < 0) {
      Map M;
      M.path = p;
      reloadIfChanged(p);
      M.handle = ts->get_texture_handle(OIIO::ustring(p));
      int nch = 0;
      if (!M.handle || !ts->get_texture_info(M.handle, nullptr, 0, OIIO::ustring("channels"), OIIO::TypeDesc::INT, &nch) || nch < 1)
        throw InputError("cannot read alpha texture of material '" + mt.name + "': " + oneLine(ts->geterror()), p);
      M.channel = alphaChannel(nch);
      M.hasAlphaChannel = nch == 2 || nch >= 4;
      found = int(maps_.size());
      maps_.push_back(M);
    }
    // The material's diffuse map as its alpha map (glTF MASK / BLEND) means that map's alpha channel: an image
    // without one (RGB, grey) leaves the material opaque instead of testing its first colour channel.
    if (p == mt.diffuseMap.path && !maps_[size_t(found)].hasAlphaChannel) continue;
    matMap_[i] = found;
  }
}

float AlphaMaps::lookup(int k, float u, float v, PerThread* thr) const {
  const Map& M = maps_[k];
  OIIO::TextureOpt to;
  to.swrap = to.twrap = OIIO::TextureOpt::WrapPeriodic;
  to.interpmode = OIIO::TextureOpt::InterpBilinear;
  to.mipmode = OIIO::TextureOpt::MipModeNoMIP;
  to.firstchannel = M.channel;
  float a = 1.f;
  auto* ts = textureSystem();
  if (!ts->texture(M.handle, thr, to, u, 1.f - v, 0.f, 0.f, 0.f, 0.f, 1, &a)) {
    if (!failed_.exchange(true)) {
      std::lock_guard<std::mutex> l(errMutex_);
      firstError_ = M.path + ": texture lookup failed: " + oneLine(ts->geterror());
    }
    a = 1.f;
  }
  return a;
}

std::string AlphaMaps::firstError() const {
  std::lock_guard<std::mutex> l(errMutex_);
  return firstError_;
}

}  // namespace lodgraph::alpha
