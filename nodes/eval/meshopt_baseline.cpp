// Mesh-only baselines (issue 8; Loubet & Neyret 2017, Sec. 6.3, Fig. 12/13): meshoptimizer simplification of the
// whole input to a compact byte budget. Rules and accounting: meshopt_baseline.hpp.
#include "eval/meshopt_baseline.hpp"

#include <algorithm>
#include <cfloat>
#include <limits>
#include <string>

#include <meshoptimizer.h>
#include <OpenMesh/Core/System/omstream.hh>

#include "export/lod_export.hpp"
#include "lodgraph/error.hpp"

namespace lodgraph::eval {

namespace {

struct Buffers {
  std::vector<float> positions;
  std::vector<uint32_t> indices;
};

Buffers buffersOf(const Mesh& m) {
  Buffers b;
  b.positions.reserve(m.om().n_vertices() * 3);
  for (auto v : m.om().vertices()) {
    const auto& p = m.om().point(v);
    for (int i = 0; i < 3; ++i) b.positions.push_back(float(p[i]));
  }
  b.indices.reserve(m.om().n_faces() * 3);
  for (auto f : m.om().faces()) {
    int k = 0;
    for (auto h : m.om().fh_range(f)) {
      b.indices.push_back(uint32_t(m.om().to_vertex_handle(h).idx()));
      ++k;
    }
    if (k != 3) throw InputError("face " + std::to_string(f.idx()) + " of " + m.sourceName + " is not a triangle");
  }
  return b;
}

// Compact bytes of an index buffer as a mesh: its distinct vertices and its non-degenerate triangles.
size_t estimateBytes(const std::vector<uint32_t>& idx, std::vector<uint32_t>& stamp, uint32_t& epoch) {
  ++epoch;
  size_t verts = 0, tris = 0;
  for (size_t t = 0; t + 2 < idx.size(); t += 3) {
    uint32_t a = idx[t], b = idx[t + 1], c = idx[t + 2];
    if (a == b || b == c || a == c) continue;
    ++tris;
    for (uint32_t v : {a, b, c})
      if (stamp[v] != epoch) {
        stamp[v] = epoch;
        ++verts;
      }
  }
  return lodexport::compactMeshBytes(verts, tris);
}

// OpenMesh's add_face preconditions (boundary or isolated vertices, free half-edges), checked first so that
// refused faces do not print OpenMesh errors; add_face may still refuse (re-linking), handled by the caller.
bool canAddFace(const TriMesh& om, const TriMesh::VertexHandle v[3]) {
  for (int i = 0; i < 3; ++i) {
    if (!om.is_isolated(v[i]) && !om.is_boundary(v[i])) return false;
    auto h = om.find_halfedge(v[i], v[(i + 1) % 3]);
    if (h.is_valid() && !om.is_boundary(h)) return false;
  }
  return true;
}

}  // namespace

MeshoptIndices meshoptSimplifyIndices(const std::vector<float>& positions, const std::vector<uint32_t>& indices,
                                      MeshoptMode mode, size_t targetTriangles, float maxError) {
  const float err = maxError > 0.f ? maxError : FLT_MAX;
  MeshoptIndices r;
  const size_t nv = positions.size() / 3;
  r.indices.resize(indices.size());
  if (indices.empty()) return r;
  const size_t target = std::min(targetTriangles, indices.size() / 3) * 3;
  size_t n = 0;
  if (mode == MeshoptMode::Simplify)
    n = meshopt_simplify(r.indices.data(), indices.data(), indices.size(), positions.data(), nv, 3 * sizeof(float),
                         target, err, 0, &r.relativeError);
  else
    n = meshopt_simplifySloppy(r.indices.data(), indices.data(), indices.size(), positions.data(), nv,
                               3 * sizeof(float), target, err, &r.relativeError);
  r.indices.resize(n);
  return r;
}

size_t compactBytes(const Mesh& m) { return lodexport::compactMeshBytes(m.vertexCount(), m.faceCount()); }

Mesh meshFromIndices(const Mesh& in, const std::vector<uint32_t>& idx, size_t* droppedDegenerate, Interrupter& intr) {
  const TriMesh& om = in.om();
  const size_t nv = om.n_vertices();
  if (idx.size() % 3) throw ComputeError("index buffer size " + std::to_string(idx.size()) + " is not a multiple of 3");
  std::vector<OpenMesh::Vec3d> centroid(om.n_faces());
  for (auto f : om.faces()) {
    OpenMesh::Vec3d c(0, 0, 0);
    for (auto v : om.fv_range(f)) c += om.point(v);
    centroid[f.idx()] = c / 3.0;
  }
  Mesh out;
  out.materials = in.materials;
  out.colorSpace = in.colorSpace;
  out.sourceName = in.sourceName;
  std::vector<TriMesh::VertexHandle> vmap(nv);
  size_t dropped = 0;
  const size_t nt = idx.size() / 3;
  for (size_t t = 0; t < nt; ++t) {
    if ((t & 4095) == 0) intr.checkpoint(nt ? float(t) / float(nt) : 0.f);
    uint32_t vi[3] = {idx[3 * t], idx[3 * t + 1], idx[3 * t + 2]};
    for (uint32_t v : vi)
      if (v >= nv) throw ComputeError("index " + std::to_string(v) + " out of range (" + std::to_string(nv) + " vertices)");
    if (vi[0] == vi[1] || vi[1] == vi[2] || vi[0] == vi[2]) {
      ++dropped;
      continue;
    }
    TriMesh::VertexHandle sv[3] = {TriMesh::VertexHandle(int(vi[0])), TriMesh::VertexHandle(int(vi[1])),
                                   TriMesh::VertexHandle(int(vi[2]))};
    const OpenMesh::Vec3d c = (om.point(sv[0]) + om.point(sv[1]) + om.point(sv[2])) / 3.0;
    // Source face: the incident face of a, b or c whose centroid is closest to c (ties: lowest index).
    TriMesh::FaceHandle best;
    double bestD = std::numeric_limits<double>::infinity();
    for (auto v : sv)
      for (auto f : om.vf_range(v)) {
        const double d = (centroid[f.idx()] - c).sqrnorm();
        if (d < bestD || (d == bestD && f.idx() < best.idx())) {
          bestD = d;
          best = f;
        }
      }
    if (!best.is_valid()) throw ComputeError("output vertex " + std::to_string(vi[0]) + " has no incident input face");
    // Per-corner UVs.
    OpenMesh::Vec2f uv[3];
    for (int i = 0; i < 3; ++i) {
      TriMesh::HalfedgeHandle chosen;
      for (auto h : om.fh_range(best))
        if (om.to_vertex_handle(h) == sv[i]) chosen = h;
      if (!chosen.is_valid()) {
        int bestFace = std::numeric_limits<int>::max();
        for (auto h : om.vih_range(sv[i])) {
          auto f = om.face_handle(h);
          if (f.is_valid() && f.idx() < bestFace) {
            bestFace = f.idx();
            chosen = h;
          }
        }
      }
      uv[i] = chosen.is_valid() ? om.texcoord2D(chosen) : OpenMesh::Vec2f(0.f, 0.f);
    }
    TriMesh::VertexHandle dv[3];
    for (int i = 0; i < 3; ++i) {
      auto& m = vmap[sv[i].idx()];
      if (!m.is_valid()) m = out.editOm().add_vertex(om.point(sv[i]));
      dv[i] = m;
    }
    TriMesh::FaceHandle nf;
    if (canAddFace(out.om(), dv)) {
      // add_face may still refuse (boundary re-linking): handled below, so its message is muted meanwhile.
      const bool wasOn = omerr().is_enabled();
      if (wasOn) omerr().disable();
      nf = out.addTriangle(dv[0], dv[1], dv[2]);
      if (wasOn) omerr().enable();
    }
    if (!nf.is_valid()) {  // non-manifold in OpenMesh's sense: own copies of the three vertices
      for (int i = 0; i < 3; ++i) dv[i] = out.editOm().add_vertex(om.point(sv[i]));
      nf = out.addTriangle(dv[0], dv[1], dv[2]);
      if (!nf.is_valid()) throw ComputeError("cannot add output triangle " + std::to_string(t));
    }
    for (auto h : out.om().fh_range(nf)) {
      auto v = out.om().to_vertex_handle(h);
      for (int i = 0; i < 3; ++i)
        if (v == dv[i]) out.editOm().set_texcoord2D(h, uv[i]);
    }
    out.albedo[nf] = in.albedo[best];
    out.specular[nf] = in.specular[best];
    out.sggx[nf] = in.sggx[best];
    out.coverage[nf] = in.coverage[best];
    out.material[nf] = in.material[best];
    out.macro[nf] = in.macro[best];
    out.source[nf] = in.source[best];
  }
  if (droppedDegenerate) *droppedDegenerate = dropped;
  return out;
}

MeshoptResult meshoptToBytes(const Mesh& in, MeshoptMode mode, size_t targetBytes, Interrupter& intr, float maxError) {
  MeshoptResult res;
  res.trianglesIn = in.faceCount();
  res.verticesIn = in.vertexCount();
  res.bytesIn = compactBytes(in);
  res.targetBytes = targetBytes;
  const Buffers buf = buffersOf(in);
  const size_t T = res.trianglesIn;
  const float scale = buf.positions.empty() ? 0.f
                                            : meshopt_simplifyScale(buf.positions.data(), res.verticesIn, 3 * sizeof(float));
  std::vector<uint32_t> stamp(res.verticesIn, 0);
  uint32_t epoch = 0;

  MeshoptIndices chosen;
  size_t chosenTarget = T;
  auto finish = [&](MeshoptIndices&& r, size_t target) {
    res.mesh = meshFromIndices(in, r.indices, &res.droppedDegenerate, intr);
    res.trianglesOut = res.mesh.faceCount();
    res.verticesOut = res.mesh.vertexCount();
    res.bytes = compactBytes(res.mesh);
    res.relativeError = r.relativeError;
    res.absoluteError = double(r.relativeError) * double(scale);
    res.targetTriangles = target;
    res.budgetMet = res.bytes <= targetBytes;
  };

  if (targetBytes >= res.bytesIn || T == 0) {
    finish(MeshoptIndices{buf.indices, 0.f}, T);
    res.minimumBytes = res.bytes;
    res.minimumTriangles = res.trianglesOut;
    return res;
  }
  intr.checkpoint(0.f);
  MeshoptIndices minimum = meshoptSimplifyIndices(buf.positions, buf.indices, mode, 0, maxError);
  ++res.calls;
  const size_t minBytes = estimateBytes(minimum.indices, stamp, epoch);
  res.minimumBytes = minBytes;
  res.minimumTriangles = minimum.indices.size() / 3;
  if (minBytes > targetBytes) {  // unreachable: the smallest result meshoptimizer can make
    finish(std::move(minimum), 0);
    return res;
  }
  // Bisection on the target triangle count, keeping the largest-bytes result within the (effective) budget.
  // Vertices duplicated for non-manifold faces are only known once the mesh is built: if the built mesh
  // exceeds the budget, the effective budget shrinks by the excess and the search repeats (a few rounds).
  size_t budget = targetBytes;
  for (int round = 0; round < 6; ++round) {
    size_t lo = 0, hi = T;  // lo: feasible (its result is `chosen`), hi: infeasible
    chosen = minimum;
    chosenTarget = 0;
    size_t chosenBytes = minBytes;
    if (chosenBytes > budget) break;
    const size_t tol = std::max<size_t>(1, T / 4096);
    while (hi - lo > tol) {
      intr.checkpoint(0.9f * float(res.calls) / float(res.calls + 20));
      const size_t mid = lo + (hi - lo) / 2;
      MeshoptIndices r = meshoptSimplifyIndices(buf.positions, buf.indices, mode, mid, maxError);
      ++res.calls;
      const size_t b = estimateBytes(r.indices, stamp, epoch);
      if (b <= budget) {
        lo = mid;
        if (b >= chosenBytes) {
          chosen = std::move(r);
          chosenTarget = mid;
          chosenBytes = b;
        }
      } else {
        hi = mid;
      }
    }
    // meshopt_simplifySloppy's grid search (0.18) makes its result jump with the target on large meshes of
    // disjoint pieces, so bisection can end far below the budget: then sweep targets geometrically (x0.85 from
    // the input's count) and keep the largest result within the budget.
    if (chosenBytes < budget / 2) {
      for (double t = double(T); t >= 1.0; t *= 0.85) {
        intr.checkpoint(0.9f * float(res.calls) / float(res.calls + 20));
        MeshoptIndices r = meshoptSimplifyIndices(buf.positions, buf.indices, mode, size_t(t), maxError);
        ++res.calls;
        const size_t b = estimateBytes(r.indices, stamp, epoch);
        if (b <= budget && b > chosenBytes) {
          chosen = std::move(r);
          chosenTarget = size_t(t);
          chosenBytes = b;
        }
      }
    }
    finish(MeshoptIndices(chosen), chosenTarget);
    if (res.budgetMet) return res;
    // Shrink the effective budget by the built/estimated ratio (duplicated vertices scale with the result).
    const double ratio = double(chosenBytes) / double(std::max<size_t>(res.bytes, 1));
    budget = size_t(double(budget) * ratio * 0.98);
  }
  if (!res.budgetMet) {  // fall back to the smallest result (always within the budget here up to duplicates)
    finish(std::move(minimum), 0);
  }
  return res;
}

}  // namespace lodgraph::eval
