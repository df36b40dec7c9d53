// Resource limit of the voxelizer (issue #9): a conservative upper bound of the number of candidate
// voxels Voxelize would enumerate (paper Sec. 5.3, Algorithm 1: every voxel whose ray-origin support
// plus the ray length touches a triangle), computed in O(triangles) without enumerating or allocating
// anything, so an absurd voxel size is refused before the sparse mask is built.
#pragma once
#include <cstdint>

#include "voxel/ray_voxelizer.hpp"

namespace lodgraph::voxel {

// Planning figure for the memory of one candidate voxel: the candidate list (12 bytes), the sparse
// mask, the per-chunk and final replay records of the non-empty ones (20 bytes + 6 per histogram
// entry) — about 64 bytes for foliage (a few distinct first-hit faces per voxel).
constexpr double kBytesPerCandidateVoxel = 64.0;

// Upper bound of candidateVoxels(soup, r, origin, s).size(): min over (a) the cells of the whole
// geometry's cell range dilated like the candidates, (b) the sum over triangles of the volume (in
// voxels) of the triangle, or of its cell box for the small ones the enumeration takes whole, grown by
// the dilation + 1 voxel (each candidate's unit cube lies inside it; cubes are disjoint): the box
// product, and for large triangles Steiner's formula of the triangle grown by a ball, 2ρA + (π/2)ρ²P +
// (4/3)πρ³. Returned as a double (may exceed 2^64); +inf for non-finite geometry.
double candidateVoxelUpperBound(const TriangleSoup& soup, double r, const std::array<double, 3>& origin, Sampling s,
                                double sigma = kAlgorithm1Sigma);

}  // namespace lodgraph::voxel
