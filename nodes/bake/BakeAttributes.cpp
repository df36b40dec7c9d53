// BakeAttributes node: Loubet & Neyret 2017, Sec. 4.2 (per-triangle reflectance from texture
// sampling; GGX roughness → SGGX). Colour management: color/color_config.hpp. Sampling: bake/bake.hpp.
#include "bake/BakeAttributes.hpp"

#include <filesystem>

#include "lodgraph/data/facedata.hpp"

namespace lodgraph {

Table bakeStatsTable(const bake::BakeResult& r, const color::ColorConfig& cfg) {
  Table t;
  t.data["faces"] = r.mesh.faceCount();
  t.data["textured_faces"] = r.texturedFaces;
  t.data["samples"] = r.samples;
  t.data["min_face_samples"] = r.minFaceSamples;
  t.data["max_face_samples"] = r.maxFaceSamples;
  t.data["items"] = r.items;
  t.data["working_colorspace"] = cfg.sceneLinear;
  t.data["ocio_config"] = cfg.source;
  double cov = 0;
  for (float c : r.coverage) cov += c;
  t.data["mean_coverage"] = r.coverage.empty() ? 0.0 : cov / double(r.coverage.size());
  nlohmann::json tex = nlohmann::json::array();
  for (const auto& x : r.textures)
    tex.push_back({{"path", x.path}, {"material", x.material}, {"slot", x.slot}, {"colorspace", x.colorSpace},
                   {"reason", x.reason}, {"width", x.width}, {"height", x.height}, {"missing", x.missing}});
  t.data["textures"] = tex;
  return t;
}

namespace {
bake::BakeOptions optionsFrom(const Json& p) {
  bake::BakeOptions o;
  o.minSamples = int(p.at("min_samples").get<int64_t>());
  o.maxSamples = int(p.at("max_samples").get<int64_t>());
  o.samplesPerTexel = p.at("samples_per_texel").get<double>();
  o.sggxEpsilon = p.at("sggx_epsilon").get<double>();
  o.albedoColorSpace = p.at("albedo_colorspace").get<std::string>();
  o.specularColorSpace = p.at("specular_colorspace").get<std::string>();
  o.missing = p.at("missing_texture").get<std::string>() == "constant" ? bake::MissingTexture::Constant
                                                                         : bake::MissingTexture::Error;
  return o;
}
}  // namespace

NodeType makeBakeAttributesNodeType() {
  NodeType t;
  t.name = "BakeAttributes";
  t.version = 6;  // 5: exact colour means for materials without alpha weighting; 6: a colour map's alpha only where it is the material's alpha, associated-alpha files (EXR) un-premultiplied
  t.category = "bake";
  t.doc =
      "Bakes per-triangle diffuse albedo, specular albedo, SGGX matrix and alpha coverage from the mesh's "
      "textures (Loubet & Neyret 2017, Sec. 4.2): the area-average of each texture over the triangle's UV "
      "footprint, from stratified sub-triangle samples looked up with OIIO's TextureSystem (filter "
      "derivatives = sample spacing, MIP-mapped, periodic wrap), colour textures converted to the OCIO "
      "config's scene_linear space per texel first (associated-alpha files such as EXR un-premultiplied first); "
      "alpha is the alpha map's (channel 3 of 4, 1 of 2, else 0), and a colour map's own alpha counts only where "
      "it is the alpha map (glTF MASK / BLEND; an RGB map named so is opaque), straight colour weighted by it; "
      "when every sample of a material weighs the same (no alpha) its albedo and specular are the exact area means of the texture's "
      "bilinear level 0 over the footprint (texel integral) instead of sampled; roughness α → S = n nᵀ + α²(I − n nᵀ) + εI; normal maps "
      "pre-filtered into the SGGX (normal maps are MIP-filtered as second moments E[v vᵀ], so the SGGX keeps "
      "the normal spread inside each sample's footprint). Faces are baked in items (blocks of one material) "
      "cached one by one in the run's cache, keyed by the material, the contents of the textures it reads and the "
      "faces' positions and UVs: after an edit of one texture only the faces of the materials reading it are "
      "re-baked. Coverage is also output on its own port so "
      "geometry-only consumers stay cached when only colours change.";
  t.inputs = {{"mesh", "Mesh", "mesh with materials and per-corner UVs (from ReadMesh)"}};
  t.outputs = {{"mesh", "Mesh", "the input mesh with per-face albedo, specular, sggx, coverage; colorSpace = working space"},
               {"coverage", "FaceData", "per-face alpha coverage in [0,1] (FaceData named \"coverage\")"},
               {"stats", "Table", "sample counts, textures with their colour spaces, working colour space"}};
  t.params = {
      fileParam("ocio_config", "", "OCIO 2.1 config file; empty: $OCIO, else lodgraph's built-in config "
                                   "(lin_rec709 working space, srgb_tx textures). ocio:// URIs need OCIO 2.2 and are refused."),
      stringParam("albedo_colorspace", "", "Colour space of diffuse textures (a name or alias in the config); "
                                           "empty: the config's file rules, else texture_paint (8/16-bit) / scene_linear (float)."),
      stringParam("specular_colorspace", "", "Colour space of specular textures; empty: as for albedo_colorspace."),
      intParam("min_samples", 1, 1, 65536, "samples per triangle",
               "Fewest sub-triangle samples per textured triangle (rounded up to a square n²). Default 1."),
      intParam("max_samples", 256, 1, 65536, "samples per triangle",
               "Most sub-triangle samples per textured triangle (rounded down to n²); each sample's MIP-filtered "
               "lookup covers its share of a larger footprint (colours, alpha and normal-map moments are linear, "
               "so they stay area averages). Default 256: 64 is 3.5x faster on oak_film but biases coverage (leaves "
               "-2%; a striped leaf pair rendered against its alpha-tested reference: +4.5% coverage bias vs < 3% "
               "at 256, tests/unit/test_render_node.cpp). Faces smaller than their footprint cap get fewer samples."),
      floatParam("samples_per_texel", 1.0, 0.0, 1024.0, "samples per texel",
                 "Sample density over the triangle's footprint in level-0 texels of its largest texture. Default 1.",
                 true),
      floatParam("sggx_epsilon", 1e-4, 0.0, 0.1, "", "ε of the ε·I added to each SGGX matrix to keep it invertible. Default 1e-4."),
      enumParam("missing_texture", "error", {"error", "constant"},
                "error: a missing texture file is an input error naming the file and material; constant: warn and use "
                "the material's constant factor (no texture, no normal perturbation)."),
  };
  t.validate = [](const Json& p) {
    if (p.contains("min_samples") && p.contains("max_samples") &&
        p.at("min_samples").get<int64_t>() > p.at("max_samples").get<int64_t>())
      throw ParamError("max_samples", "must be >= min_samples");
  };
  t.hashExtra = [](HashContext& ctx) {
    const Json& p = ctx.params();
    auto cfg = color::loadColorConfig(p.value("ocio_config", std::string()));
    ctx.addExternal("ocio config " + cfg->source, hashBytes(cfg->cacheId));
    Value v = ctx.inputValue("mesh");
    if (!v) return;
    auto mesh = v.as<Mesh>();
    const bool constant = p.value("missing_texture", std::string("error")) == "constant";
    for (const auto& f : bake::usedTextureFiles(*mesh)) {
      if (std::filesystem::exists(f)) ctx.addFile(f);
      else if (constant) ctx.addExternal("missing texture " + f, hashBytes("missing"));
      else throw InputError("texture not found", f);
    }
  };
  t.compute = [](ComputeContext& ctx) {
    auto mesh = ctx.requireInput<Mesh>("mesh");
    auto cfg = color::loadColorConfig(ctx.getString("ocio_config"));
    const bake::ItemCache items = [&ctx](const Hash128& key, const std::function<std::vector<uint8_t>()>& make) {
      return ctx.cachedItem(key, make);
    };
    bake::BakeResult r = bake::bakeAttributes(*mesh, *cfg, optionsFrom(ctx.params()), ctx.interrupter(), &items);
    for (const auto& w : r.warnings) ctx.log().warn(w);
    for (const auto& x : r.textures)
      if (!x.missing)
        ctx.log().info(x.slot + " texture " + x.path + " (material '" + x.material + "'): " + x.colorSpace + " [" + x.reason + "]");
    ctx.log().info("baked " + std::to_string(r.mesh.faceCount()) + " faces with " + std::to_string(r.samples) +
                   " samples (" + std::to_string(r.itemsBaked) + " of " + std::to_string(r.items) +
                   " items baked, the others from the item cache); working colour space " + cfg->sceneLinear + " (" + cfg->source + ")");
    auto cov = std::make_shared<FaceData>();
    cov->name = "coverage";
    cov->components = 1;
    cov->values = r.coverage;
    auto stats = std::make_shared<const Table>(bakeStatsTable(r, *cfg));
    ctx.output<Mesh>("mesh", std::make_shared<const Mesh>(std::move(r.mesh)));
    ctx.output<FaceData>("coverage", std::shared_ptr<const FaceData>(std::move(cov)));
    ctx.output<Table>("stats", stats);
  };
  return t;
}

static const bool kRegistered = registerNode(makeBakeAttributesNodeType());

}  // namespace lodgraph
