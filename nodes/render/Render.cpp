// Render node: Loubet & Neyret 2017, Sec. 6.3 (rendering LoDs) and Fig. 12 (image-space error).
#include "render/Render.hpp"

#include <cstdio>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/table.hpp"
#include "render/render_io.hpp"

namespace lodgraph {

namespace {

render::V3 vec3Param(const Json& p, const std::string& name) {
  const Json& v = p.at(name);
  return {v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>()};
}

ParamSpec vec3Param(std::string name, Json def, std::string unit, std::string doc) {
  ParamSpec s;
  s.name = std::move(name);
  s.type = ParamType::Vec3;
  s.defaultValue = std::move(def);
  s.unit = std::move(unit);
  s.doc = std::move(doc);
  return s;
}

bool frameFromTable(const Table& t, render::V3& lo, render::V3& hi) {
  const Json& d = t.data;
  if (!d.contains("bounds_min") || !d.contains("bounds_max")) return false;
  const Json &a = d["bounds_min"], &b = d["bounds_max"];
  if (!a.is_array() || !b.is_array() || a.size() != 3 || b.size() != 3) return false;
  for (int k = 0; k < 3; ++k) {
    if (!a[k].is_number() || !b[k].is_number()) return false;
    lo[k] = a[k].get<double>();
    hi[k] = b[k].get<double>();
  }
  return true;
}

}  // namespace

NodeType makeRenderNodeType() {
  render::registerRenderImagesType();
  NodeType t;
  t.name = "Render";
  t.version = 2;  // 2: a diffuse map without an alpha channel named as the alpha map is opaque
  t.category = "render";
  t.doc =
      "Deterministic CPU renders (Embree) for appearance evaluation (Loubet & Neyret 2017, Sec. 6.3, Fig. 12): a "
      "reference mesh alpha-tested with its textures (alpha map at the hit UV; MASK materials at their cutoff, "
      "blended ones as stochastic coverage) or a LoD = mesh (per-face coverage) + microflake volume (sigma_t(w) = "
      "rho sqrt(w^T S w), integrated exactly voxel by voxel; the mesh occludes the volume). Orthographic cameras "
      "framing a box (8 around + 2 elevated by default), pixel footprint `pixel_size`. Passes: coverage (1 - "
      "transmittance) and a shaded preview (sun + uniform sky; diffuse albedo + SGGX-NDF specular on the mesh; "
      "single scattering with the diffuse (stochastic) and specular SGGX phase functions plus a sky term in the "
      "volume). n x n stratified jittered samples per pixel with counter-based random numbers: same bytes for any "
      "thread count. Files: linear EXR (RGBA premultiplied) and display PNG per camera.";
  t.inputs = {{"mesh", "Mesh", "Mesh to render: the reference (ReadMesh + BakeAttributes output: materials with alpha maps, "
                               "per-face albedo) or a LoD's mesh (per-face attributes). Optional.", true},
              {"volume", "Volume", "A LoD's volume (density, sggx_diag, sggx_offdiag, albedo[, specular_albedo] grids). "
                                   "Optional.", true},
              {"frame", "Table", "Framing box as a Table with bounds_min / bounds_max (e.g. MeshInfo of the reference) so "
                                 "reference and LoDs get identical cameras. Optional: else frame_min/frame_max, else "
                                 "the bounds of what is rendered.", true}};
  t.outputs = {{"images", "Renders", "Per-camera cameras, coverage images and shaded RGBA images (linear, premultiplied)."},
               {"files", "Files", "<path>_<kk>.exr (linear RGBA float) and <path>_<kk>.png (display) per camera; "
                                  "empty when path is empty."},
               {"stats", "Table", "spp, rays cast, voxel steps, camera count and sizes."}};
  t.params = {
      enumParam("views", "orbit", {"orbit", "axes"},
                "Camera set: orbit = 8 horizontal views every 45 deg around the up axis + 2 views 60 deg above the "
                "horizon (azimuths 22.5 and 202.5 deg); axes = the 6 views along -x,+x,-y,+y,-z,+z. Default orbit."),
      enumParam("up_axis", "y", {"x", "y", "z"}, "Up axis of the asset (the orbit axis). Default y (OBJ convention)."),
      floatParam("pixel_size", 0.0, 0.0, 1e30, "world units",
                 "Pixel footprint (the LoD's resolution r_k in the chain). 0 (default): the frame's largest projected "
                 "side spans image_size - 2*margin pixels."),
      intParam("image_size", 256, 8, 8192, "pixels", "Largest image side when pixel_size = 0. Default 256."),
      intParam("margin", 2, 0, 256, "pixels", "Empty border around the framed box. Default 2."),
      vec3Param("frame_min", Json::array({0.0, 0.0, 0.0}), "world units",
                "Framing box minimum (used when the frame input is not connected and frame_min != frame_max). Default "
                "(0,0,0) with frame_max (0,0,0) = unset."),
      vec3Param("frame_max", Json::array({0.0, 0.0, 0.0}), "world units", "Framing box maximum. Default (0,0,0) = unset."),
      intParam("spp", 16, 1, 4096, "samples per pixel",
               "Samples per pixel, rounded up to a square n^2 (stratified n x n jitter). Default 16."),
      intParam("seed", 0, 0, 9007199254740991.0, "", "Seed of the counter-based random numbers. Default 0."),
      enumParam("alpha", "textures", {"textures", "faces"},
                "Alpha source: textures = the materials' alpha maps at the hit UV (reference meshes); faces = the "
                "per-face coverage as a stochastic alpha test (LoD meshes). Default textures (faces without an "
                "alpha map use the material constants, or the per-face coverage without material)."),
      vec3Param("sun_direction", Json::array({0.3, 1.0, 0.2}), "direction",
                "Direction toward the sun (normalised). Default (0.3, 1, 0.2) (high sun for y-up assets)."),
      floatParam("sun_irradiance", 2.5, 0.0, 1e6, "linear irradiance", "Sun irradiance E (white). Default 2.5."),
      floatParam("sky_radiance", 0.4, 0.0, 1e6, "linear radiance",
                 "Uniform white sky radiance L over the whole sphere (ambient, not occluded). Default 0.4."),
      boolParam("shading", true, "Compute the shaded pass (false: coverage only, shaded pass black). Default true."),
      pathParam("path", "", "Output prefix for <path>_<kk>.exr / .png (kk = camera index). Default empty: no files."),
      fileParam("ocio_config", "",
                "OCIO 2.1 config for the PNG display transform (the image's working space -> display/view). Default "
                "empty: the plain sRGB OETF."),
      stringParam("display", "", "OCIO display (empty: the config's default display)."),
      stringParam("view", "", "OCIO view (empty: the display's default view)."),
      vec3Param("background", Json::array({1.0, 1.0, 1.0}), "linear RGB",
                "Background composited under the PNGs (the EXRs keep alpha). Default white."),
  };
  t.hashExtra = [](HashContext& h) {
    if (h.params().at("alpha").get<std::string>() != "textures") return;
    Value v = h.inputValue("mesh");
    if (!v) return;
    for (const auto& f : render::alphaTextureFiles(*v.as<Mesh>())) h.addFile(f);
  };
  t.compute = [](ComputeContext& c) {
    auto mesh = c.input<Mesh>("mesh");
    auto vol = c.input<Volume>("volume");
    auto frame = c.input<Table>("frame");
    if (!mesh && !vol) throw InputError("connect a mesh and/or a volume to render");
    const Json& P = c.params();
    render::V3 lo, hi;
    const render::V3 fmin = vec3Param(P, "frame_min"), fmax = vec3Param(P, "frame_max");
    if (frame) {
      if (!frameFromTable(*frame, lo, hi))
        throw InputError("the frame table needs numeric bounds_min and bounds_max arrays of 3 (e.g. from MeshInfo)");
    } else if (fmin != fmax) {
      lo = fmin;
      hi = fmax;
    } else if (!render::sceneBounds(mesh.get(), vol.get(), lo, hi)) {
      throw InputError("nothing to frame: the mesh and volume are empty; connect a frame or set frame_min/frame_max");
    } else {
      c.log().info("framing the rendered geometry's own bounds: connect `frame` to compare renders");
    }
    render::CameraOptions co;
    co.views = c.getString("views") == "axes" ? render::Views::Axes : render::Views::Orbit;
    const std::string up = c.getString("up_axis");
    co.upAxis = up == "x" ? 0 : up == "y" ? 1 : 2;
    co.pixelSize = c.getFloat("pixel_size");
    co.imageSize = int(c.getInt("image_size"));
    co.margin = int(c.getInt("margin"));
    auto cams = render::makeCameras(lo, hi, co);
    render::RenderOptions ro;
    ro.spp = int(c.getInt("spp"));
    ro.seed = uint64_t(c.getInt("seed"));
    ro.alpha = c.getString("alpha") == "faces" ? render::AlphaSource::Faces : render::AlphaSource::Textures;
    ro.sunDirection = vec3Param(P, "sun_direction");
    ro.sunIrradiance = c.getFloat("sun_irradiance");
    ro.skyRadiance = c.getFloat("sky_radiance");
    ro.shading = c.getBool("shading");
    render::RenderStats st;
    auto imgs = std::make_shared<render::RenderImages>(
        render::renderScene(mesh.get(), vol.get(), cams, ro, c.interrupter(), &st));
    auto files = std::make_shared<FileSet>();
    const std::string path = c.getString("path");
    if (!path.empty()) {
      render::DisplayOptions d;
      const std::string cfg = c.getString("ocio_config");
      if (!cfg.empty()) d.config = color::loadColorConfig(cfg);
      d.display = c.getString("display");
      d.view = c.getString("view");
      const render::V3 bg = vec3Param(P, "background");
      d.background = {float(bg[0]), float(bg[1]), float(bg[2])};
      for (size_t i = 0; i < cams.size(); ++i) {
        char suffix[32];
        std::snprintf(suffix, sizeof suffix, "_%02zu", i);
        files->files.push_back({path + suffix + ".exr", render::encodeExr(imgs->shaded[i])});
        files->files.push_back({path + suffix + ".png", render::encodeDisplayPng(imgs->shaded[i], d)});
      }
    }
    auto stats = std::make_shared<Table>();
    stats->data = imgs->info;
    Json cj = Json::array();
    for (const auto& cam : cams)
      cj.push_back({{"width", cam.width}, {"height", cam.height}, {"pixel_size", cam.pixelSize},
                    {"dir", {cam.dir[0], cam.dir[1], cam.dir[2]}}});
    stats->data["cameras"] = cj;
    stats->data["frame_min"] = {lo[0], lo[1], lo[2]};
    stats->data["frame_max"] = {hi[0], hi[1], hi[2]};
    c.output<render::RenderImages>("images", std::shared_ptr<const render::RenderImages>(imgs));
    c.output<FileSet>("files", std::shared_ptr<const FileSet>(files));
    c.output<Table>("stats", std::shared_ptr<const Table>(stats));
  };
  return t;
}

static const bool kRegistered = registerNode(makeRenderNodeType());

}  // namespace lodgraph
