// glTF 2.0 reader. Input stage of Loubet & Neyret 2017 (Sec. 4.2: per-triangle reflectance from the
// input's materials). Conventions documented in gltf_reader.hpp.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include "io/gltf_reader.hpp"

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "io/obj_reader.hpp"
#include "lodgraph/hash.hpp"

namespace lodgraph::io {

namespace fs = std::filesystem;

namespace {

using Mat4 = std::array<double, 16>;  // column-major, as glTF

Mat4 identity() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }
Mat4 mul(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int c = 0; c < 4; ++c)
    for (int rr = 0; rr < 4; ++rr) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + rr] * b[c * 4 + k];
      r[c * 4 + rr] = s;
    }
  return r;
}
Mat4 nodeMatrix(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    Mat4 m;
    for (int i = 0; i < 16; ++i) m[i] = n.matrix[i];
    return m;
  }
  Mat4 t = identity(), r = identity(), s = identity();
  if (n.translation.size() == 3)
    for (int i = 0; i < 3; ++i) t[12 + i] = n.translation[i];
  if (n.rotation.size() == 4) {
    double x = n.rotation[0], y = n.rotation[1], z = n.rotation[2], w = n.rotation[3];
    r = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
         2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
         2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
         0, 0, 0, 1};
  }
  if (n.scale.size() == 3)
    for (int i = 0; i < 3; ++i) s[i * 5] = n.scale[i];
  return mul(t, mul(r, s));
}
double det3(const Mat4& m) {
  return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) + m[8] * (m[1] * m[6] - m[5] * m[2]);
}

bool storeImageBytes(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                     const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);  // encoded bytes, decoded later by OIIO
  image->as_is = true;
  return true;
}

// Reads accessor element i as up to 4 doubles.
struct AccessorView {
  const tinygltf::Accessor* acc = nullptr;
  const unsigned char* base = nullptr;
  size_t stride = 0;
  int ncomp = 0;
  size_t count = 0;
  AccessorView(const tinygltf::Model& m, int index, const std::string& file, const char* what) {
    if (index < 0 || index >= int(m.accessors.size()))
      throw InputError(std::string(what) + ": accessor index out of range", file);
    acc = &m.accessors[index];
    if (acc->sparse.isSparse) throw InputError(std::string(what) + ": sparse accessors are not supported", file);
    ncomp = tinygltf::GetNumComponentsInType(acc->type);
    count = acc->count;
    if (acc->bufferView < 0) throw InputError(std::string(what) + ": accessor without a buffer view", file);
    const auto& bv = m.bufferViews.at(acc->bufferView);
    const auto& buf = m.buffers.at(bv.buffer);
    const int csize = tinygltf::GetComponentSizeInBytes(acc->componentType);
    if (csize <= 0 || ncomp <= 0) throw InputError(std::string(what) + ": bad accessor type", file);
    stride = bv.byteStride ? bv.byteStride : size_t(csize) * ncomp;
    const size_t start = bv.byteOffset + acc->byteOffset;
    if (count > 0 && start + stride * (count - 1) + size_t(csize) * ncomp > buf.data.size())
      throw InputError(std::string(what) + ": accessor reads past the end of its buffer", file);
    base = buf.data.data() + start;
  }
  double get(size_t i, int c) const {
    const unsigned char* p = base + i * stride;
    switch (acc->componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: { float v; std::memcpy(&v, p + 4 * c, 4); return v; }
      case TINYGLTF_COMPONENT_TYPE_DOUBLE: { double v; std::memcpy(&v, p + 8 * c, 8); return v; }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: { double v = p[c]; return acc->normalized ? v / 255.0 : v; }
      case TINYGLTF_COMPONENT_TYPE_BYTE: { int8_t v; std::memcpy(&v, p + c, 1); return acc->normalized ? std::max(v / 127.0, -1.0) : v; }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t v; std::memcpy(&v, p + 2 * c, 2); return acc->normalized ? v / 65535.0 : v; }
      case TINYGLTF_COMPONENT_TYPE_SHORT: { int16_t v; std::memcpy(&v, p + 2 * c, 2); return acc->normalized ? std::max(v / 32767.0, -1.0) : v; }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t v; std::memcpy(&v, p + 4 * c, 4); return v; }
      case TINYGLTF_COMPONENT_TYPE_INT: { int32_t v; std::memcpy(&v, p + 4 * c, 4); return v; }
    }
    return 0;
  }
};

}  // namespace

std::vector<std::string> gltfExternalBuffers(const std::string& path) {
  std::vector<std::string> out;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(c));
  if (ext != ".gltf") return out;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open file", path);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw InputError(std::string("invalid glTF JSON: ") + e.what(), path);
  }
  const std::string dir = fs::absolute(fs::path(path)).parent_path().string();
  if (j.contains("buffers") && j["buffers"].is_array())
    for (const auto& b : j["buffers"])
      if (b.contains("uri") && b["uri"].is_string()) {
        std::string u = b["uri"].get<std::string>();
        if (u.rfind("data:", 0) != 0) out.push_back(resolveAssetPath(dir, u));
      }
  return out;
}

MeshSoup readGltf(const std::string& path, Interrupter& intr) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(storeImageBytes, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(c));
  if (!fs::exists(path)) throw InputError("cannot open file", path);
  bool ok = ext == ".glb" ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                          : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) {
    std::string e = err.empty() ? "cannot parse glTF" : err;
    while (!e.empty() && e.back() == '\n') e.pop_back();
    for (char& c : e)
      if (c == '\n') c = ';';
    throw InputError(e, path);
  }
  MeshSoup s;
  s.sourceName = path;
  s.dependencies = gltfExternalBuffers(path);
  if (!warn.empty()) s.warnings.push_back(path + ": tinygltf: " + warn);
  const std::string dir = fs::absolute(fs::path(path)).parent_path().string();

  // Images → paths.
  std::vector<std::string> imagePath(model.images.size());
  for (size_t i = 0; i < model.images.size(); ++i) {
    const auto& im = model.images[i];
    if (!im.uri.empty() && im.uri.rfind("data:", 0) != 0 && im.image.empty()) {
      imagePath[i] = resolveAssetPath(dir, im.uri);
    } else if (!im.image.empty()) {
      std::string e = im.mimeType == "image/jpeg" ? ".jpg" : im.mimeType == "image/png" ? ".png" : ".img";
      fs::path d = fs::temp_directory_path() / "lodgraph-gltf-images";
      fs::create_directories(d);
      std::string_view bytes(reinterpret_cast<const char*>(im.image.data()), im.image.size());
      fs::path p = d / (hashBytes(bytes).hex() + e);
      if (!fs::exists(p)) {
        fs::path tmp = p;
        tmp += ".tmp" + std::to_string(std::hash<std::thread::id>()(std::this_thread::get_id()));
        {
          std::ofstream o(tmp, std::ios::binary);
          o.write(bytes.data(), std::streamsize(bytes.size()));
          if (!o) throw InputError("cannot write embedded image to " + tmp.string(), path);
        }
        fs::rename(tmp, p);
      }
      imagePath[i] = p.string();
    }
  }
  auto texRef = [&](int texIndex, const std::string& mat, const char* slot) {
    TextureRef r;
    if (texIndex < 0) return r;
    if (texIndex >= int(model.textures.size()))
      throw InputError("material '" + mat + "': " + slot + " texture index out of range", path);
    const auto& t = model.textures[texIndex];
    if (t.source < 0 || t.source >= int(imagePath.size()) || imagePath[t.source].empty())
      throw InputError("material '" + mat + "': " + slot + " texture has no image", path);
    if (t.sampler >= 0 && t.sampler < int(model.samplers.size())) {
      const auto& sm = model.samplers[t.sampler];
      if (sm.wrapS != TINYGLTF_TEXTURE_WRAP_REPEAT || sm.wrapT != TINYGLTF_TEXTURE_WRAP_REPEAT)
        s.warnings.push_back(path + ": material '" + mat + "' " + slot +
                             ": clamp/mirror wrap modes are sampled with periodic wrap");
    }
    r.path = imagePath[t.source];
    return r;
  };
  for (size_t i = 0; i < model.materials.size(); ++i) {
    const auto& gm = model.materials[i];
    Material m;
    m.name = gm.name.empty() ? "material" + std::to_string(i) : gm.name;
    m.location = fs::path(path).filename().string() + ":materials/" + std::to_string(i);
    const auto& pbr = gm.pbrMetallicRoughness;
    const double metal = std::clamp(pbr.metallicFactor, 0.0, 1.0);
    Rgb bc;
    for (int c = 0; c < 3; ++c) bc[c] = float(pbr.baseColorFactor.size() == 4 ? pbr.baseColorFactor[c] : 1.0);
    const float a = float(pbr.baseColorFactor.size() == 4 ? pbr.baseColorFactor[3] : 1.0);
    for (int c = 0; c < 3; ++c) {
      m.diffuse[c] = float(bc[c] * (1.0 - metal));
      m.specular[c] = float(0.04 * (1.0 - metal) + metal * bc[c]);
    }
    m.roughness = float(std::clamp(pbr.roughnessFactor, 0.0, 1.0) * std::clamp(pbr.roughnessFactor, 0.0, 1.0));
    m.diffuseMap = texRef(pbr.baseColorTexture.index, m.name, "baseColorTexture");
    if (!m.diffuseMap.path.empty()) {
      m.diffuseMap.colorSpace = "srgb_tx";
      if (metal > 0) m.specularMap = m.diffuseMap;
    }
    m.roughnessMap = texRef(pbr.metallicRoughnessTexture.index, m.name, "metallicRoughnessTexture");
    if (!m.roughnessMap.path.empty()) {
      // The map holds perceptual roughness: α = (factor · texel)²; bake squares the product.
      m.roughness = float(std::clamp(pbr.roughnessFactor, 0.0, 1.0));
      s.warnings.push_back(path + ": material '" + m.name +
                           "': per-texel metallic (B channel) is not used; metallicFactor applies");
    }
    m.normalMap = texRef(gm.normalTexture.index, m.name, "normalTexture");
    if (gm.alphaMode == "MASK" || gm.alphaMode == "BLEND") {
      m.opacity = a;
      m.alphaMap = m.diffuseMap;
      m.alphaMap.colorSpace.clear();
      m.alphaCutoff = gm.alphaMode == "MASK" ? float(gm.alphaCutoff) : -1.f;
    }
    m.doubleSided = gm.doubleSided;
    s.materials.push_back(m);
  }
  s.materialsDefined = s.materials.size();
  int32_t defaultMat = -1;

  // Scene traversal.
  std::vector<std::pair<int, Mat4>> stack;
  std::vector<int> roots;
  int scene = model.defaultScene >= 0 ? model.defaultScene : (model.scenes.empty() ? -1 : 0);
  if (scene >= 0 && scene < int(model.scenes.size())) {
    roots = model.scenes[scene].nodes;
  } else {
    std::vector<bool> child(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && c < int(child.size())) child[c] = true;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!child[i]) roots.push_back(int(i));
  }
  for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.push_back({*it, identity()});
  size_t visited = 0;
  while (!stack.empty()) {
    auto [ni, parent] = stack.back();
    stack.pop_back();
    if (ni < 0 || ni >= int(model.nodes.size())) throw InputError("node index out of range", path);
    if (++visited > 10 * model.nodes.size() + 10) throw InputError("node hierarchy has a cycle", path);
    const auto& node = model.nodes[ni];
    const Mat4 world = mul(parent, nodeMatrix(node));
    for (auto c = node.children.rbegin(); c != node.children.rend(); ++c) stack.push_back({*c, world});
    if (node.mesh < 0) continue;
    if (node.mesh >= int(model.meshes.size())) throw InputError("node mesh index out of range", path);
    const bool flip = det3(world) < 0;
    const auto& mesh = model.meshes[node.mesh];
    for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      intr.checkpoint();
      const auto& prim = mesh.primitives[pi];
      const std::string what = "mesh '" + mesh.name + "' primitive " + std::to_string(pi);
      if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
          prim.mode != TINYGLTF_MODE_TRIANGLE_FAN && prim.mode != -1) {
        s.warnings.push_back(path + ": " + what + ": non-triangle primitive mode " + std::to_string(prim.mode) + " skipped");
        continue;
      }
      auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) throw InputError(what + " has no POSITION", path);
      AccessorView P(model, pos->second, path, "POSITION");
      const int32_t base = int32_t(s.positions.size());
      for (size_t i = 0; i < P.count; ++i) {
        double x = P.get(i, 0), y = P.get(i, 1), z = P.get(i, 2);
        OpenMesh::Vec3d q(world[0] * x + world[4] * y + world[8] * z + world[12],
                          world[1] * x + world[5] * y + world[9] * z + world[13],
                          world[2] * x + world[6] * y + world[10] * z + world[14]);
        if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2]))
          throw InputError(what + ": non-finite position", path);
        s.positions.push_back(q);
      }
      int32_t uvBase = -1;
      auto tc = prim.attributes.find("TEXCOORD_0");
      if (tc != prim.attributes.end()) {
        AccessorView T(model, tc->second, path, "TEXCOORD_0");
        if (T.count != P.count) throw InputError(what + ": TEXCOORD_0 count differs from POSITION", path);
        uvBase = int32_t(s.uvs.size());
        // glTF's UV origin is the top-left; flip v to the OBJ/OpenGL convention used everywhere else.
        for (size_t i = 0; i < T.count; ++i) s.uvs.emplace_back(float(T.get(i, 0)), float(1.0 - T.get(i, 1)));
      }
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        AccessorView I(model, prim.indices, path, "indices");
        idx.resize(I.count);
        for (size_t i = 0; i < I.count; ++i) {
          double v = I.get(i, 0);
          if (v < 0 || v >= double(P.count)) throw InputError(what + ": index out of range", path);
          idx[i] = uint32_t(v);
        }
      } else {
        idx.resize(P.count);
        for (size_t i = 0; i < P.count; ++i) idx[i] = uint32_t(i);
      }
      std::vector<std::array<uint32_t, 3>> tris;
      if (prim.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (size_t i = 2; i < idx.size(); ++i)
          tris.push_back(i % 2 ? std::array<uint32_t, 3>{idx[i - 1], idx[i - 2], idx[i]}
                               : std::array<uint32_t, 3>{idx[i - 2], idx[i - 1], idx[i]});
      } else if (prim.mode == TINYGLTF_MODE_TRIANGLE_FAN) {
        for (size_t i = 2; i < idx.size(); ++i) tris.push_back({idx[0], idx[i - 1], idx[i]});
      } else {
        if (idx.size() % 3) throw InputError(what + ": index count not a multiple of 3", path);
        for (size_t i = 0; i + 2 < idx.size(); i += 3) tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
      }
      int32_t mat = prim.material;
      if (mat < 0 || mat >= int(s.materials.size())) {
        if (defaultMat < 0) {
          Material d;
          d.name = "gltf_default";
          d.roughness = 1.f;  // glTF default material: baseColor 1, metallic 1, roughness 1
          d.diffuse = {0.f, 0.f, 0.f};
          d.specular = {1.f, 1.f, 1.f};
          d.location = fs::path(path).filename().string();
          defaultMat = int32_t(s.materials.size());
          s.materials.push_back(d);
        }
        mat = defaultMat;
      }
      for (auto t : tris) {
        if (flip) std::swap(t[1], t[2]);
        for (int k = 0; k < 3; ++k) {
          SoupCorner c;
          c.position = base + int32_t(t[k]);
          c.uv = uvBase >= 0 ? uvBase + int32_t(t[k]) : -1;
          s.corners.push_back(c);
        }
        s.triMaterial.push_back(mat);
        s.triSource.push_back(int32_t(s.facesRead++));
      }
    }
  }
  return s;
}

}  // namespace lodgraph::io
