// Artifact-free voxelization by ray casting (paper Sec. 5.2, 5.3, Algorithm 1).
//
// For every candidate voxel, nbRays rays are cast with origin = centre + (U[0,1)^3 - 1/2)·r +
// N(0, σ·r) per axis (σ = VoxelizeParams::originSigma, 0.6 in Algorithm 1; issue #8 measures the coarse-level
// coverage bias this kernel width causes; the Gaussian truncated at 3σ so that the sampling support is bounded: the
// convolution of the cube pdf with *any* pdf keeps Σ_i D_i constant, so the truncation keeps the
// artifact-free property of Sec. 5.3 exactly), direction uniform on the sphere, length r, first hit
// only. Pocc = hits / rays (Eq. 5.1). The "naive" mode is the baseline of Fig. 11(a) / Sec. 5.1
// ("occlusion of the geometry contained in cubes"): origins uniform in the voxel cube and each ray
// clipped to the cube, so only geometry inside the voxel counts. (Origins uniform in the cube with
// unclipped rays would not be a baseline: Σ_i D_i is then already constant, the paper's own "simple
// solution" of Sec. 5.3.)
//
// Cut-out leaves (partial alpha coverage c of a face): a stochastic alpha test in an Embree
// intersection filter accepts a candidate hit on face f for ray j of voxel v iff u(v, j, f) < c, with
// u a counter-based uniform number of (voxel key, ray index, face id). Occlusion and closest-hit
// queries therefore agree ray by ray, and a face of coverage c occludes with probability c.
// Texture alpha (TriangleSoup::texAlpha): for a triangle whose material has an alpha map, c is instead
// the map's alpha at the hit's UV times the material opacity (common/alpha_maps.hpp, the renderer's
// lookup), and a MASK material (cutoff >= 0) accepts iff c >= cutoff. The alpha detail inside a leaf
// quad is kept, and two quads with the same mask (crossed leaf pairs) occlude where the leaf is, not
// as independent coverage-c faces.
//
// Determinism: every random number is a pure function (SplitMix64 finaliser of a counter) of the
// seed, the voxel coordinate, the ray index and a stream position; voxels are processed in fixed
// chunks whose results are concatenated in coordinate order, so the output is identical for any
// thread count.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <memory>

#include "lodgraph/interrupter.hpp"
#include "voxel/qmc.hpp"
#include "voxel/voxel_hits.hpp"

namespace lodgraph::alpha {
class AlphaMaps;
}

namespace lodgraph::voxel {

// Random: Algorithm 1 with i.i.d. counter-based random numbers. Naive: the cube baseline of Fig. 11a.
// Sobol: Algorithm 1's distribution sampled by a per-voxel Owen-scrambled 5-D Sobol sequence (qmc.hpp):
// same expectation (unbiased), lower variance, so fewer rays give the same Pocc error.
enum class Sampling { Random, Naive, Sobol };
const char* samplingName(Sampling s);
// How rays are traced. Intersect: rtcIntersect1 for every ray. OccludedThenIntersect: rtcOccluded1
// for every ray (Pocc), then rtcIntersect1 only for rays that are occluded (first-hit face). Both
// give identical records (same rays, same alpha decisions).
// Packet16: rtcIntersect16 on 16 consecutive rays of a voxel (their origins are spatially coherent);
// the fastest measured (tests/bench/bench_voxel.cpp).
enum class TraceMode { Packet16, Intersect, OccludedThenIntersect };

// σ of Algorithm 1's Gaussian origin offset, in voxel sizes (the paper's 0.6).
constexpr double kAlgorithm1Sigma = 0.6;

struct VoxelizeParams {
  double voxelSize = 0;                 // r (world units, > 0)
  std::array<double, 3> origin{0, 0, 0};
  int rays = 200;                       // rays per candidate voxel (1..65535)
  uint64_t seed = 0;
  Sampling sampling = Sampling::Random;
  // σ of the Gaussian part of the origin pdf (random/sobol), in voxel sizes, in [0, 2]:
  // D_i = cube ⊗ N(0, σ) keeps Σ_i D_i constant for any σ (Sec. 5.3; σ = 0 is the paper's plain cube
  // pdf). It widens the low-pass kernel of the voxelization: the Pocc profile of an opaque plane has
  // variance r²/12 + σ²r² + l²/6 along its normal (test Voxelize.PrefilterVarianceClosedForm), and in the
  // renders that blur of optical depth across silhouettes raises coverage (1 − e^(−τ) is concave), by a
  // fraction ∝ r / object size (issue #8's coarse-level bias).
  double originSigma = kAlgorithm1Sigma;
  TraceMode trace = TraceMode::Packet16;
  // > 0: the face histogram holds the first-hit faces of only the first `attributeHits` hitting rays
  // of a voxel (an unbiased sample of the hit attributes, see the docs of the Voxelize node). 0: all.
  int attributeHits = 0;
};

// The texture alpha test of one triangle: map index into TriangleSoup::alphaMaps (-1: the triangle uses
// its constant coverage), the material opacity multiplying the map, the MASK cutoff (< 0: stochastic)
// and the corner UVs in the triangle's vertex order.
struct TexAlpha {
  int32_t map = -1;
  float opacity = 1.f;
  float cutoff = -1.f;
  float uv[6] = {0, 0, 0, 0, 0, 0};
};

// Geometry to voxelize: float positions, triangles, the face id each triangle reports and its alpha
// coverage in [0,1] (0: never hit, 1: opaque).
struct TriangleSoup {
  std::vector<std::array<float, 3>> positions;
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<uint32_t> faceIds;   // per triangle
  std::vector<float> coverage;     // per triangle (ignored for texture-alpha triangles)
  uint64_t faceCount = 0;          // face count of the mesh the ids refer to
  // Texture alpha: empty, or per triangle (map >= 0: alpha-tested at the hit UV against alphaMaps).
  std::vector<TexAlpha> texAlpha;
  std::shared_ptr<const alpha::AlphaMaps> alphaMaps;
};

// Whether triangle t can stop a ray at all (coverage > 0, or alpha-tested against a texture).
inline bool mayHit(const TriangleSoup& s, size_t t) {
  if (!s.texAlpha.empty() && s.texAlpha[t].map >= 0) return true;
  return s.coverage.empty() || s.coverage[t] > 0.f;
}

// ---- counter-based random numbers --------------------------------------------------------------
inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
inline uint64_t voxelKey(const std::array<int32_t, 3>& c, uint64_t seed) {
  uint64_t k = mix64(seed ^ 0x7a3c5e1f2b4d6987ULL);
  k = mix64(k ^ uint64_t(uint32_t(c[0])));
  k = mix64(k ^ (uint64_t(uint32_t(c[1])) << 21) ^ 0x1111);
  return mix64(k ^ (uint64_t(uint32_t(c[2])) << 42) ^ 0x2222);
}
// Uniform [0,1) for the stochastic alpha test of (voxel, ray, face).
inline float alphaUniform(uint64_t key, uint32_t ray, uint32_t face) {
  uint64_t x = mix64(key ^ mix64((uint64_t(ray) << 32) ^ face ^ 0x5bd1e9955bd1e995ULL));
  return float(x >> 40) * 0x1p-24f;
}
struct CounterRng {
  uint64_t base, ctr = 0;
  explicit CounterRng(uint64_t b) : base(b) {}
  uint64_t next() { return mix64(base + (++ctr) * 0x9e3779b97f4a7c15ULL); }
};

struct RaySample {
  std::array<float, 3> org, dir;
  float tfar;  // ray length: r, or (naive) the distance to the voxel cube's exit if shorter
};
// Ray j of the voxel with centre `centre` (Algorithm 1, or the naive cube baseline). Directions: z
// uniform in [-1,1], azimuth from a uniform point of the unit disc (Marsaglia's rejection, no trig).
// Gaussian offsets: the inverse CDF of N(0,1) truncated to [-3,3], tabulated (8192 intervals, linear
// interpolation; the exact table CDF is piecewise linear, a valid smooth pdf, so Σ_i D_i stays
// constant: Sec. 5.3 holds for the convolution of the cube with any pdf).
// Sobol: see qmc.hpp (direction from dims 0-1, origin offsets from dims 2-4 by the exact inverse CDF of
// the cube-plus-Gaussian distribution).
RaySample sampleRay(uint64_t key, uint32_t j, const std::array<double, 3>& centre, double r, Sampling s,
                    double sigma = kAlgorithm1Sigma);

// The per-voxel state of sampleRay (seeds derived once per voxel); sample(j) == sampleRay(key, j, ...).
struct VoxelRaySampler {
  VoxelRaySampler(uint64_t key, const std::array<double, 3>& centre, double r, Sampling s,
                  double sigma = kAlgorithm1Sigma);
  RaySample sample(uint32_t j) const;
  uint64_t key;
  std::array<double, 3> centre;
  double r;
  Sampling s;
  double sigma;                               // Gaussian σ of the origin offsets (voxel sizes)
  const qmc::CubeGaussInverseCdf* inv = nullptr;  // Sobol: inverse CDF of cube ⊗ N(0, σ)
  uint32_t scramble[5];  // Sobol: per-dimension Owen scrambling seeds
};

// Voxel i's centre: origin + (i + 1/2)·r.
inline std::array<double, 3> voxelCentre(const std::array<int32_t, 3>& c, const std::array<double, 3>& origin,
                                         double r) {
  return {origin[0] + (c[0] + 0.5) * r, origin[1] + (c[1] + 0.5) * r, origin[2] + (c[2] + 0.5) * r};
}
// Half-width (per axis, world units) of the region ray origins of a voxel can reach, around its centre.
double originSupport(Sampling s, double r, double sigma = kAlgorithm1Sigma);
// Dilation in voxels so that every voxel whose support (origins + ray length r) touches a triangle is
// found from the cells the triangle overlaps.
int candidateDilation(Sampling s, double sigma = kAlgorithm1Sigma);

// Candidate voxels, sorted lexicographically: every voxel whose sampling support touches a
// triangle (conservative; sparse: OpenVDB mask of overlapped cells dilated by candidateDilation()).
std::vector<std::array<int32_t, 3>> candidateVoxels(const TriangleSoup& soup, double r,
                                                    const std::array<double, 3>& origin, Sampling s,
                                                    Interrupter& intr, double sigma = kAlgorithm1Sigma);

// Casts the rays for every candidate voxel and returns the record of the non-empty ones.
VoxelHits voxelize(const TriangleSoup& soup, const VoxelizeParams& p, Interrupter& intr);

}  // namespace lodgraph::voxel
