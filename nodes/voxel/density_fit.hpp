// Per-voxel microflake parameters from the voxelization record (paper Sec. 5.4, Sec. 5.2).
//
// Density: solve 1 − (1/4π) ∫ exp(−ρ σ(ω) l) dω = Pocc for ρ, with σ(ω) = sqrt(ωᵀ S ω) the SGGX
// projected area and l the ray length (= r). S is first normalised so its largest eigenvalue is 1
// (the magnitude goes into ρ; Mitsuba 3 uses the density maximum as majorant, so σ(ω) ≤ 1 is needed).
// The sphere integral is reduced analytically to one octant of S's eigenbasis (σ depends only on
// the squared eigen-coordinates), with the pole on the largest eigenvector, and evaluated by a
// product rule: composite Gauss–Legendre in cos θ on graded panels (4·⌈order/2⌉ nodes, clustered at the
// equator for dense flat voxels) × Gauss–Legendre in φ (order nodes). Newton's method starts below the
// root (Jensen bound) and keeps a bisection bracket as a safeguard.
// Saturation: Pocc is capped at 1 − 1/(2·rays) (half a ray of the estimator's resolution), so a
// fully occluded voxel gets a finite density (for S = I: ρ·l = ln(2·rays)).
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/hash.hpp"
#include "lodgraph/interrupter.hpp"
#include "voxel/voxel_hits.hpp"

namespace lodgraph::voxel {

// Symmetric 3x3 eigen-decomposition (Jacobi): eigenvalues ascending, eigenvectors as columns.
void eigenSym3(const std::array<double, 6>& S, std::array<double, 3>& evals, std::array<std::array<double, 3>, 3>& evecs);

// Octant quadrature in the eigenbasis: nodes store the squared direction components.
struct OctantQuadrature {
  int order = 0;
  double finestPanel = 0;             // width of the μ panel at the equator
  std::vector<double> x2, y2, z2, w;  // Σ w = 1
  // Accurate (1e-4 on ρ) for ρ l up to maxRhoL (the default panels cover a few hundred; more are added above 320).
  explicit OctantQuadrature(int order, double maxRhoL = 0);
};

struct DensityFit {
  double density = 0;      // ρ (1 / world units)
  Sggx S{};                // normalised SGGX (largest eigenvalue 1), Mitsuba order
  int iterations = 0;
};

// Mean of exp(−ρ l σ(ω)) over the sphere, for S given in Mitsuba order (not necessarily normalised).
double transmittance(const std::array<double, 6>& S, double rhoL, const OctantQuadrature& q);
// Solves for ρ. pocc is used as given (callers apply the cap); 0 <= pocc < 1.
DensityFit fitDensity(double pocc, const std::array<double, 6>& S, double rayLength, const OctantQuadrature& q);
inline double poccCap(int rays) { return 1.0 - 0.5 / double(rays); }

// Per-voxel aggregated attributes (each hit weighted equally; linear SGGX mixing).
struct VoxelAttributes {
  std::array<int32_t, 3> coord;
  double pocc = 0;
  std::array<double, 3> albedo{}, specular{};
  std::array<double, 6> sggxMean{};  // un-normalised mean
  DensityFit fit;
};

struct AggregateParams {
  int quadratureOrder = 12;
  int lod = 0;
  bool writeColor = true;
  size_t fitBlock = 16384;  // voxels per cached density-fit block (see aggregateHits)
};

// Per-face attribute arrays (face index = the ids in the record).
struct FaceAttributes {
  std::vector<Rgb> albedo, specular;
  std::vector<Sggx> sggx;
  std::string colorSpace;
  static FaceAttributes fromMesh(const Mesh& m);
};

// A per-item cache (ComputeContext::cachedItem): returns the bytes stored under a key, or make()'s.
using ItemCache = std::function<std::vector<uint8_t>(const Hash128&, const std::function<std::vector<uint8_t>()>&)>;

// With `cache`, the density fits (the costly part) are cached per block of voxels, keyed by the block's
// capped Pocc and mean SGGX values: a re-aggregation whose SGGX is unchanged (a colour-only texture
// edit) re-uses them. The result is the same bytes with or without a cache.
std::vector<VoxelAttributes> aggregateHits(const VoxelHits& hits, const FaceAttributes& fa, const AggregateParams& p,
                                           Interrupter& intr, const ItemCache* cache = nullptr);
// Builds the grids (density, albedo [+ color], specular_albedo, sggx_diag, sggx_offdiag) and metadata.
std::shared_ptr<Volume> buildVolume(const VoxelHits& hits, const std::vector<VoxelAttributes>& attrs,
                                    const AggregateParams& p, const std::string& colorSpace, int resolution);
// Stats: voxel count, rays, .vdb bytes, compact encoding bytes (Fig. 12: 16 bytes per voxel plus
// 3 index bytes per voxel up to 256 voxels per axis, 6 beyond).
nlohmann::json volumeStats(const VoxelHits& hits, const Volume& v, int resolution, size_t vdbBytes);

}  // namespace lodgraph::voxel
