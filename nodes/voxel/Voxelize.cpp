// Voxelize node: paper Sec. 5.2 (occlusion by ray casting, Eq. 5.1) and Sec. 5.3 (Algorithm 1).
#include "voxel/Voxelize.hpp"

#include <cmath>
#include <cstdio>

#include "voxel/voxel_budget.hpp"
#include "voxel/voxel_hits.hpp"

namespace lodgraph {

voxel::TriangleSoup buildVoxelSoup(const Mesh& mesh, VoxelFaceSelection sel, const FaceData* coverage,
                                   const FaceData* select, std::shared_ptr<const alpha::AlphaMaps> maps) {
  const std::string where = mesh.sourceName.empty() ? std::string("mesh") : mesh.sourceName;
  const size_t nf = mesh.faceCount();
  if (coverage && (coverage->components != 1 || coverage->faceCount() != nf))
    throw InputError("coverage has " + std::to_string(coverage->faceCount()) + " faces x " +
                         std::to_string(coverage->components) + " components, expected " + std::to_string(nf) + " x 1",
                     where);
  if (sel == VoxelFaceSelection::Select) {
    if (!select) throw InputError("faces = \"select\" needs the 'select' input connected", where);
    if (select->components != 1 || select->faceCount() != nf)
      throw InputError("select has " + std::to_string(select->faceCount()) + " faces, expected " + std::to_string(nf), where);
  }
  voxel::TriangleSoup s;
  s.faceCount = nf;
  const bool tex = maps && maps->size() > 0;
  if (tex) s.alphaMaps = maps;
  s.positions.reserve(mesh.vertexCount());
  if (const int64_t bad = firstNonFiniteVertex(mesh.om()); bad >= 0)
    throw InputError("vertex " + std::to_string(bad) + " has a non-finite position", where);
  for (auto v : mesh.om().vertices()) {
    auto p = mesh.om().point(v);
    s.positions.push_back({float(p[0]), float(p[1]), float(p[2])});
  }
  for (auto f : mesh.om().faces()) {
    size_t i = size_t(f.idx());
    if (sel == VoxelFaceSelection::SubResolution && mesh.macro[f] != 0) continue;
    if (sel == VoxelFaceSelection::Select && select->at(i) == 0.f) continue;
    float c = coverage ? coverage->at(i) : mesh.coverage[f];
    if (!(c >= 0.f && c <= 1.f))
      throw InputError("face " + std::to_string(i) + " has coverage " + std::to_string(c) + " outside [0,1]", where);
    std::array<uint32_t, 3> t;
    voxel::TexAlpha ta;
    int k = 0;
    for (auto h : mesh.om().fh_range(f)) {  // the corners in fv_range order, with their UVs
      if (k == 3) throw InputError("face " + std::to_string(i) + " is not a triangle", where);
      t[k] = uint32_t(mesh.om().to_vertex_handle(h).idx());
      const auto tc = mesh.om().texcoord2D(h);
      ta.uv[2 * k] = tc[0];
      ta.uv[2 * k + 1] = tc[1];
      ++k;
    }
    if (k != 3) throw InputError("face " + std::to_string(i) + " is not a triangle", where);
    s.triangles.push_back(t);
    s.faceIds.push_back(uint32_t(i));
    s.coverage.push_back(c);
    if (tex) {
      const int mi = mesh.material[f];
      ta.map = maps->mapOfMaterial(mi);
      if (ta.map >= 0) {
        const Material& mt = mesh.materials[size_t(mi)];
        ta.opacity = mt.opacity;
        ta.cutoff = mt.alphaCutoff >= 0 ? mt.alphaCutoff : -1.f;
      }
      s.texAlpha.push_back(ta);
    }
  }
  return s;
}

NodeType makeVoxelizeNodeType() {
  registerVoxelHitsType();
  NodeType t;
  t.name = "Voxelize";
  t.version = 4;  // 2: param alpha (default coverage: the same records as version 1); 3: param origin_sigma (default 0.6: the same records); 4: alpha "texture": a diffuse map without an alpha channel named as the alpha map is opaque
  t.category = "volume";
  t.doc =
      "Artifact-free voxelization by ray casting (paper Sec. 5.2-5.3, Algorithm 1). For every candidate voxel "
      "(every voxel whose ray-origin support, +-(0.5+3*origin_sigma)*r around its centre plus the ray length r, touches a "
      "selected triangle; found sparsely), casts `rays` rays with origin = centre + (U[0,1)^3 - 1/2)*r + N(0, origin_sigma r) "
      "per axis (Gaussian truncated at 3 sigma; origin_sigma = 0.6 in the paper), uniform direction, length r, first hit only. Partial alpha "
      "coverage is a stochastic alpha test in an Embree filter (a face of coverage c stops a ray with probability "
      "c, decided by a counter-based random number of (voxel, ray, face)). Output: the replay record of per-voxel "
      "ray and hit counts and first-hit face histograms; VoxelAggregate turns it into Pocc, mean attributes and "
      "density without casting rays. With alpha = texture, faces whose material has an alpha map are instead alpha-tested "
      "at the hit's UV against the map (the renderer's lookup; times the material opacity, MASK materials against "
      "their cutoff), keeping the alpha detail inside a leaf quad and the correlation of quads sharing a mask. "
      "Deterministic for any thread count.";
  t.inputs = {{"mesh", "Mesh", "Geometry to voxelize (positions and faces; macro flags for faces=sub_resolution).", false},
              {"coverage", "FaceData", "Per-face alpha coverage in [0,1] (FaceData \"coverage\" of the baking node). "
                                       "Unconnected: the mesh's coverage property.", true},
              {"select", "FaceData", "Per-face selection (nonzero = voxelize) for faces=select.", true}};
  t.outputs = {{"hits", "VoxelHits", "Per non-empty voxel: coordinate, rays, hits, first-hit face histogram."}};
  ParamSpec origin;
  origin.name = "origin";
  origin.type = ParamType::Vec3;
  origin.defaultValue = Json::array({0.0, 0.0, 0.0});
  origin.unit = "world units";
  origin.doc = "Grid origin: voxel i covers [origin + i*r, origin + (i+1)*r). Must be identical for all LoDs so that "
               "8 voxels of LoD N make one voxel of LoD N+1. Default (0,0,0).";
  t.params = {
      floatParam("voxel_size", nullptr, 0.0, 1e30, "world units",
                 "Voxel size r (= ray length). Required; > 0.", true),
      intParam("rays", 200, 1, 65535, "rays", "Rays per candidate voxel (Algorithm 1's nbRays). Default 200 (paper). With sampling = sobol, 128 rays "
               "give a lower RMS Pocc error than 200 random rays (oak_medium, tests/unit/test_voxel_sobol.cpp), "
               "so 128 is the safe lower setting there."),
      intParam("seed", 0, 0, 9007199254740991.0, "", "Random seed (counter-based RNG per voxel and ray). Default 0."),
      origin,
      enumParam("sampling", "random", {"random", "sobol", "naive"},
                "Ray sampling: random = Algorithm 1 with i.i.d. random numbers (cube + Gaussian origins, uniform "
                "directions; artifact-free); sobol = the same distribution drawn from a per-voxel Owen-scrambled 5-D "
                "Sobol sequence (directions from 2 dims, each origin axis from 1 dim by the exact inverse CDF of "
                "cube + Gaussian; unbiased, keeps the Fig. 11 property, and 128 sobol rays give a lower RMS Pocc error than "
                "200 random rays on oak_medium, tests/unit/test_voxel_sobol.cpp); naive = uniform in the voxel cube, "
                "rays clipped to it (the aliasing baseline of Fig. 11a). Default random."),
      floatParam("origin_sigma", 0.6, 0.0, 2.0, "voxel sizes",
                 "Standard deviation of the Gaussian part of the ray-origin pdf (random and sobol sampling), in voxel "
                 "sizes. 0.6 (default) is Algorithm 1. Any value keeps the artifact-free property of Sec. 5.3 (the origin "
                 "pdfs cube * Gaussian sum to a constant; 0 is the paper's plain cube pdf). It sets the width of the "
                 "voxelization's low-pass kernel: an opaque plane's Pocc profile has variance (1/12 + sigma^2 + 1/6) r^2 "
                 "along its normal (tested), 0.61 r^2 at 0.6 and 0.25 r^2 at 0. The renders blur optical depth by that kernel, "
                 "and since coverage 1 - exp(-tau) is concave, blur across silhouettes and gaps adds coverage in proportion "
                 "to r / object size (issue #8: the volume-only coverage bias that grows with the level). Default 0.6."),
      enumParam("faces", "all", {"all", "sub_resolution", "select"},
                "Faces to voxelize: all; sub_resolution = faces with macro == 0; select = faces whose 'select' "
                "input value is nonzero. Default all."),
      intParam("attribute_hits", 0, 0, 65535, "rays",
               "0: the face histogram holds the first hit of every hitting ray. N > 0: only of the first N hitting "
               "rays of each voxel (an unbiased sample of the hit attributes: given a voxel's hits, its first N are a uniform "
               "random subset since rays are i.i.d.; Pocc still uses every ray; tested). N > 0 traces occlusion rays for "
               "all rays and closest-hit rays only for the subset (1.8-2.4x faster measured on the 280k-triangle oak). Default 0."),
  };
  t.params.push_back(enumParam(
      "alpha", "coverage", {"coverage", "texture"},
      "Alpha test of partially covered faces: coverage = the per-face coverage c as a stop probability (the mean "
      "alpha of the face: loses the alpha pattern inside a leaf quad and treats quads sharing a mask, e.g. crossed "
      "leaf pairs, as independent); texture = for faces whose material has an alpha map, the map's alpha at the "
      "hit's UV (bilinear, level 0, periodic; channel 3 of RGBA, 1 of 2-channel, else 0) times the material opacity, "
      "as the stop probability of the same random number (MASK materials: stop iff alpha >= cutoff), other faces as "
      "coverage. The cache key then covers the decoded alpha channels of those maps, not their colour channels, so a "
      "colour-only texture edit keeps this node cached. The mesh must carry the UVs and materials (e.g. "
      "ApplyCoverage of ReadMesh's mesh). Default coverage."));
  // Resource limit (issue #9): checked before anything is allocated.
  t.params.push_back(intParam(
      "max_voxels", 250000000, 1, 9007199254740991.0, "candidate voxels",
      "Refuse to run when a conservative upper bound of the candidate voxels (from the triangles' extents and "
      "areas, computed without enumerating them) exceeds this. At ~64 bytes per candidate voxel the default "
      "2.5e8 (~15 GiB) fits a 24 GiB machine; raise it on bigger machines. Does not change results."));
  t.validate = [](const Json& params) {
    if (params.contains("origin")) {
      for (auto& x : params.at("origin"))
        if (!x.is_number() || !std::isfinite(x.get<double>())) throw ParamError("origin", "must be three finite numbers");
    }
  };
  // Texture alpha reads the alpha maps: their decoded alpha channels (not the files: a colour edit of an RGBA
  // map leaves the key unchanged) are part of the key.
  t.hashExtra = [](HashContext& h) {
    if (!h.params().contains("alpha") || h.params().at("alpha").get<std::string>() != "texture") return;
    Value v = h.inputValue("mesh");
    if (!v) return;
    for (const auto& f : alpha::alphaTextureFiles(*v.as<Mesh>())) h.addExternal("alpha channel " + f, alpha::alphaChannelHash(f));
  };
  t.compute = [](ComputeContext& ctx) {
    auto mesh = ctx.requireInput<Mesh>("mesh");
    auto cov = ctx.input<FaceData>("coverage");
    auto sel = ctx.input<FaceData>("select");
    std::string fs = ctx.getString("faces");
    VoxelFaceSelection fsel = fs == "all" ? VoxelFaceSelection::All
                              : fs == "sub_resolution" ? VoxelFaceSelection::SubResolution
                                                       : VoxelFaceSelection::Select;
    std::shared_ptr<const alpha::AlphaMaps> maps;
    if (ctx.getString("alpha") == "texture") maps = std::make_shared<const alpha::AlphaMaps>(*mesh);
    auto soup = buildVoxelSoup(*mesh, fsel, cov.get(), sel.get(), maps);
    voxel::VoxelizeParams p;
    p.voxelSize = ctx.getFloat("voxel_size");
    p.rays = int(ctx.getInt("rays"));
    p.seed = uint64_t(ctx.getInt("seed"));
    const Json& o = ctx.params().at("origin");
    if (!o.is_array() || o.size() != 3) throw ParamError("origin", "must be [x, y, z]");
    for (int a = 0; a < 3; ++a) p.origin[a] = o[a].get<double>();
    const std::string sm = ctx.getString("sampling");
    p.sampling = sm == "naive" ? voxel::Sampling::Naive : sm == "sobol" ? voxel::Sampling::Sobol : voxel::Sampling::Random;
    p.attributeHits = int(ctx.getInt("attribute_hits"));
    p.originSigma = ctx.getFloat("origin_sigma");
    {
      // OpenVDB's linear transforms (the volume grids) refuse a scale determinant r^3 < 3e-15.
      if (p.voxelSize * p.voxelSize * p.voxelSize < 3e-15)
        throw ParamError("voxel_size", "voxel_size " + Json(p.voxelSize).dump() +
                                           " is below the smallest voxel size of an OpenVDB grid (r^3 >= 3e-15, r >= 1.45e-5 "
                                           "world units): scale the asset up or use a coarser voxel size");
      const double bound = voxel::candidateVoxelUpperBound(soup, p.voxelSize, p.origin, p.sampling, p.originSigma);
      const double cap = double(ctx.getInt("max_voxels"));
      if (bound > cap) {
        char msg[512];
        std::snprintf(msg, sizeof msg,
                      "voxel_size %g would create up to ~%.2g candidate voxels for %zu triangles (~%.3g GiB at %g bytes "
                      "each), more than max_voxels = %.4g: raise voxel_size (or max_voxels on a bigger machine)",
                      p.voxelSize, bound, soup.triangles.size(), bound * voxel::kBytesPerCandidateVoxel / double(1ull << 30),
                      voxel::kBytesPerCandidateVoxel, cap);
        throw ParamError("voxel_size", msg);
      }
    }
    // Identical records either way (tested); occlusion queries are ~3x cheaper than closest-hit ones in
    // dense foliage, so with an attribute subset only the subset's rays pay for a closest-hit query.
    p.trace = p.attributeHits > 0 ? voxel::TraceMode::OccludedThenIntersect : voxel::TraceMode::Packet16;
    auto hits = std::make_shared<VoxelHits>(voxel::voxelize(soup, p, ctx.interrupter()));
    ctx.log().info("voxelized " + std::to_string(soup.triangles.size()) + " triangles: " +
                   std::to_string(hits->voxelCount()) + " non-empty voxels, " + std::to_string(hits->raysCast) + " rays");
    ctx.output<VoxelHits>("hits", std::move(hits));
  };
  return t;
}

static const bool kRegistered = registerNode(makeVoxelizeNodeType());

}  // namespace lodgraph
