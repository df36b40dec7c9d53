// VoxelAggregate node: paper Sec. 5.4 (density from Pocc, SGGX microflakes) and Sec. 5.2 (hit attributes
// averaged with equal weights, linear SGGX mixing). Output grids per issue 6 / paper Sec. 6.3.
#include "voxel/VoxelAggregate.hpp"

#include <cmath>

#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "voxel/voxel_hits.hpp"

namespace lodgraph {

int voxelResolution(const Mesh& mesh, double r) {
  auto [lo, hi] = mesh.bounds();
  double ext = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  return std::max(1, int(std::ceil(ext / r - 1e-9)));
}

NodeType makeVoxelAggregateNodeType() {
  registerVoxelHitsType();
  NodeType t;
  t.name = "VoxelAggregate";
  t.version = 2;  // 2: extra quadrature panels above 160 rays per voxel (flat closed form to 1e-4 tested to 2000 rays)
  t.category = "volume";
  t.doc =
      "Per-voxel parameters from a Voxelize record (paper Sec. 5.2, 5.4): Pocc = hits/rays; mean diffuse albedo, "
      "specular albedo and SGGX of the first hits (each hit weighted equally, linear SGGX mixing); the SGGX matrix "
      "normalised to a largest eigenvalue of 1 and the density rho solving 1 - (1/4pi) Int exp(-rho sigma(w) r) dw "
      "= Pocc with sigma(w) = sqrt(w^T S w) (Newton with bisection safeguard, octant Gauss-Legendre quadrature in "
      "S's eigenbasis). Pocc is capped at 1 - 1/(2 rays). Grids: density (fog volume), albedo (+ color), "
      "specular_albedo, sggx_diag, sggx_offdiag; voxel centres at origin + (i+1/2) r.";
  t.inputs = {{"hits", "VoxelHits", "Replay record from Voxelize.", false},
              {"mesh", "Mesh", "The attributed mesh whose face ids the record refers to (albedo, specular, sggx).", false}};
  t.outputs = {{"volume", "Volume", "Sparse OpenVDB grids of the voxelized level."},
               {"stats", "Table", "voxels, rays, vdb_bytes, compact_bytes (Fig. 12: 16 bytes/voxel + index bytes)."}};
  t.params = {
      intParam("quadrature", 12, 2, 64, "nodes per axis",
               "Gauss-Legendre order per axis of the octant sphere quadrature (order^2 nodes). Default 12 "
               "(rho within 1e-4 of closed forms / brute force in tests/unit/test_density_fit.cpp; cost order^2 * 2 exp per Newton step)."),
      intParam("lod", 0, 0, 64, "", "LoD index written to the metadata. Default 0."),
      boolParam("write_color", true, "Also write the diffuse albedo as a grid named 'color' (Blender's Principled "
                                     "Volume attribute). Default true."),
  };
  t.compute = [](ComputeContext& ctx) {
    auto hits = ctx.requireInput<VoxelHits>("hits");
    auto mesh = ctx.requireInput<Mesh>("mesh");
    voxel::AggregateParams p;
    p.quadratureOrder = int(ctx.getInt("quadrature"));
    p.lod = int(ctx.getInt("lod"));
    p.writeColor = ctx.getBool("write_color");
    auto fa = voxel::FaceAttributes::fromMesh(*mesh);
    // Density fits are cached per block of voxels (ComputeContext::cachedItem), so a colour-only
    // texture edit (same Pocc and SGGX) re-aggregates the albedos without re-fitting densities.
    voxel::ItemCache cache = [&ctx](const Hash128& k, const std::function<std::vector<uint8_t>()>& make) {
      return ctx.cachedItem(k, make);
    };
    auto attrs = voxel::aggregateHits(*hits, fa, p, ctx.interrupter(), &cache);
    int res = voxelResolution(*mesh, hits->voxelSize);
    auto vol = voxel::buildVolume(*hits, attrs, p, mesh->colorSpace, res);
    auto stats = std::make_shared<Table>();
    stats->data = voxel::volumeStats(*hits, *vol, res, volumeToVdbBytes(*vol).size());
    ctx.output<Volume>("volume", std::shared_ptr<const Volume>(std::move(vol)));
    ctx.output<Table>("stats", std::shared_ptr<const Table>(std::move(stats)));
  };
  return t;
}

static const bool kRegistered = registerNode(makeVoxelAggregateNodeType());

}  // namespace lodgraph
