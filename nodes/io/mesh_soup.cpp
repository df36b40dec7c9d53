// Soup → half-edge mesh: welding, degenerate-face dropping and non-manifold splitting.
// Supports Loubet & Neyret 2017 Sec. 3 (macro-surface analysis needs connectivity across UV seams)
// and Sec. 4 (edge collapses on a manifold half-edge mesh). See mesh_soup.hpp for the policy.
#include "io/mesh_soup.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace lodgraph::io {

namespace {
struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  size_t operator()(const CellKey& k) const {
    uint64_t h = uint64_t(k.x) * 0x9E3779B97F4A7C15ull;
    h ^= uint64_t(k.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= uint64_t(k.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return size_t(h);
  }
};
// Open-addressing table of position indices (linear probing, power-of-two capacity >= 2 x the most entries,
// 4 bytes a slot, no key stored: an entry is compared through its index). slot(hash, same) is the slot of the
// entry r with same(r), or the empty slot (-1) where such an entry goes.
class IndexTable {
 public:
  explicit IndexTable(size_t maxEntries) {
    size_t cap = 16;
    while (cap < 2 * maxEntries) cap *= 2;
    slots_.assign(cap, -1);
    mask_ = cap - 1;
  }
  template <class Same>
  int32_t& slot(uint64_t hash, Same&& same) {
    for (size_t i = (hash * 0x9E3779B97F4A7C15ull >> 20) & mask_;; i = (i + 1) & mask_) {
      int32_t& s = slots_[i];
      if (s < 0 || same(s)) return s;
    }
  }

 private:
  std::vector<int32_t> slots_;
  size_t mask_ = 0;
};

bool finite(const OpenMesh::Vec3d& q) { return std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]); }
}  // namespace

std::vector<int32_t> weldPositions(const std::vector<OpenMesh::Vec3d>& p, double tol, size_t* uniqueCount) {
  std::vector<int32_t> rep(p.size());
  size_t unique = 0;
  if (tol <= 0) {
    // Equal positions (-0 == +0) share the first one's index.
    auto hashOf = [](const OpenMesh::Vec3d& v) {
      uint64_t h = 0;
      for (int i = 0; i < 3; ++i) {
        const double d = v[i] == 0 ? 0.0 : v[i];  // -0 == +0
        uint64_t b;
        std::memcpy(&b, &d, 8);
        h ^= (b * 0xC2B2AE3D27D4EB4Full) + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
      }
      return h;
    };
    IndexTable seen(p.size());
    for (size_t i = 0; i < p.size(); ++i) {
      const OpenMesh::Vec3d& q = p[i];
      rep[i] = int32_t(i);
      if (!finite(q)) {  // equal to nothing (a NaN or inf coordinate): its own, kept out of the table
        ++unique;
        continue;
      }
      int32_t& s = seen.slot(hashOf(q), [&](int32_t r) { return p[size_t(r)] == q; });
      if (s >= 0) {
        rep[i] = s;
      } else {
        s = int32_t(i);
        ++unique;
      }
    }
  } else {
    // Grid of cell size 64 tol. A position's representative is the lowest-index earlier representative within
    // tol (first come: deterministic). Candidates: the representatives in the cells that the box p +- 2 tol
    // overlaps, which is p's own cell alone unless p lies within 2 tol of a cell face (~1 in 5 positions): one
    // hash lookup per position instead of the 27 of a grid of cell size tol. Complete: a match r has
    // fl(|r - p|^2) <= tol^2, so |r_x - p_x| < 2 tol on each axis, and the cell index is monotone in x
    // (fl(p_x - 2 tol) <= r_x <= fl(p_x + 2 tol)). Each cell keeps its representatives as a linked list.
    const double inv = 1.0 / (64 * tol), tol2 = tol * tol, m = 2 * tol;
    // Cells are counted from the bounding-box minimum and clamped to [0, 2^62] (fuzzing found
    // far-from-origin inputs, e.g. x = 1e20 with a unit extent, overflowing int64). Clamping is monotone, so
    // the argument above still holds.
    // The minimum over the finite positions (a NaN or -inf one would put every position in one cell).
    OpenMesh::Vec3d lo(0, 0, 0);
    bool any = false;
    for (const auto& q : p) {
      if (!finite(q)) continue;
      if (any) lo.minimize(q);
      else lo = q, any = true;
    }
    auto cell = [&](double x, double l) {
      double c = std::floor((x - l) * inv);
      return c >= 0 ? int64_t(std::min(c, 4.6e18)) : int64_t(0);  // NaN -> 0
    };
    auto cellOf = [&](const OpenMesh::Vec3d& q) { return CellKey{cell(q[0], lo[0]), cell(q[1], lo[1]), cell(q[2], lo[2])}; };
    IndexTable head(p.size());  // cell -> its last representative (a slot's cell: that of its representative)
    auto slotOf = [&](const CellKey& k) -> int32_t& {
      return head.slot(CellHash()(k), [&](int32_t r) { return cellOf(p[size_t(r)]) == k; });
    };
    std::vector<int32_t> next(p.size(), -1);  // representative -> the one added to its cell before it
    for (size_t i = 0; i < p.size(); ++i) {
      const OpenMesh::Vec3d& q = p[i];
      if (!finite(q)) {  // within tol of nothing (the distance is NaN or inf): its own, kept out of the grid
        rep[i] = int32_t(i), ++unique;
        continue;
      }
      int64_t c0[3], c1[3];
      // At most 3 cells per axis (4 tol < one cell); the bound only binds if 1 / (64 tol) overflows (a tolerance
      // below ~1e-300), where the range would otherwise run to the clamp.
      for (int k = 0; k < 3; ++k) c0[k] = cell(q[k] - m, lo[k]), c1[k] = std::min(cell(q[k] + m, lo[k]), c0[k] + 2);
      int32_t best = -1;
      for (int64_t x = c0[0]; x <= c1[0]; ++x)
        for (int64_t y = c0[1]; y <= c1[1]; ++y)
          for (int64_t z = c0[2]; z <= c1[2]; ++z) {
            for (int32_t r = slotOf({x, y, z}); r >= 0; r = next[size_t(r)])
              if ((p[size_t(r)] - q).sqrnorm() <= tol2 && (best < 0 || r < best)) best = r;
          }
      if (best >= 0) {
        rep[i] = best;
      } else {
        rep[i] = int32_t(i);
        int32_t& h = slotOf(cellOf(q));
        next[i] = h, h = int32_t(i);  // h = -1 for a fresh cell: the list ends there
        ++unique;
      }
    }
  }
  if (uniqueCount) *uniqueCount = unique;
  return rep;
}

Mesh buildMesh(const MeshSoup& soup, const BuildOptions& opt, BuildStats& st, Interrupter& intr) {
  Mesh m;
  m.sourceName = soup.sourceName;
  m.materials = soup.materials;
  st.facesRead = soup.facesRead;
  st.trianglesRead = soup.trianglesRead();
  st.verticesRead = soup.positions.size();
  st.materials = soup.materials.size();

  // Bounding-box diagonal → weld distance.
  OpenMesh::Vec3d lo(0, 0, 0), hi(0, 0, 0);
  if (!soup.positions.empty()) {
    lo = hi = soup.positions[0];
    for (const auto& q : soup.positions) {
      lo.minimize(q);
      hi.maximize(q);
    }
  }
  const double diag = (hi - lo).norm();
  std::vector<int32_t> rep;
  if (opt.weld) {
    rep = weldPositions(soup.positions, opt.weldTolerance * diag, &st.weldedVertices);
  } else {
    rep.resize(soup.positions.size());
    for (size_t i = 0; i < rep.size(); ++i) rep[i] = int32_t(i);
    st.weldedVertices = rep.size();
  }

  // Only representatives that are used by a kept face become vertices (order: first use).
  std::vector<int32_t> vmap(soup.positions.size(), -1);
  const size_t nt = soup.trianglesRead();
  m.editOm().reserve(st.weldedVertices, nt * 3 / 2, nt);
  const bool hasUv = !soup.uvs.empty();
  if (!opt.weld)  // vertex for vertex, in input order
    for (size_t i = 0; i < soup.positions.size(); ++i) vmap[i] = m.editOm().add_vertex(soup.positions[i]).idx();
  for (size_t t = 0; t < nt; ++t) {
    if ((t & 4095) == 0) intr.checkpoint(float(t) / float(std::max<size_t>(nt, 1)));
    std::array<int32_t, 3> w;
    for (int k = 0; k < 3; ++k) w[k] = rep[soup.corners[3 * t + k].position];
    bool degenerate = w[0] == w[1] || w[1] == w[2] || w[0] == w[2];
    if (!degenerate) {
      const auto& a = soup.positions[w[0]];
      const auto& b = soup.positions[w[1]];
      const auto& c = soup.positions[w[2]];
      degenerate = OpenMesh::cross(b - a, c - a).sqrnorm() == 0.0;
    }
    if (degenerate) {
      ++st.droppedDegenerate;
      continue;
    }
    std::array<TriMesh::VertexHandle, 3> vh;
    for (int k = 0; k < 3; ++k) {
      if (vmap[w[k]] < 0) vmap[w[k]] = m.editOm().add_vertex(soup.positions[w[k]]).idx();
      vh[k] = TriMesh::VertexHandle(vmap[w[k]]);
    }
    // Pre-check OpenMesh's add_face conditions (every vertex on the boundary or isolated, no
    // directed edge already used by a face) so refused faces do not spam OpenMesh's error log.
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      if (!m.om().is_isolated(vh[k]) && !m.om().is_boundary(vh[k])) ok = false;
      auto h = m.om().find_halfedge(vh[k], vh[(k + 1) % 3]);
      if (h.is_valid() && !m.om().is_boundary(h)) ok = false;
    }
    auto f = ok ? m.addTriangle(vh[0], vh[1], vh[2]) : TriMesh::FaceHandle();
    if (!f.is_valid()) {
      // Non-manifold edge/vertex or orientation conflict: split the face off on its own vertices.
      for (int k = 0; k < 3; ++k) vh[k] = m.editOm().add_vertex(soup.positions[w[k]]);
      st.duplicatedVertices += 3;
      ++st.splitNonManifold;
      f = m.addTriangle(vh[0], vh[1], vh[2]);
      if (!f.is_valid()) throw ComputeError("OpenMesh refused an isolated triangle", soup.sourceName);
    }
    m.setDefaultAttributes(f);
    m.material[f] = soup.triMaterial.empty() ? -1 : soup.triMaterial[t];
    m.source[f] = soup.triSource.empty() ? int32_t(t) : soup.triSource[t];
    if (soup.attributes) {
      const auto& A = *soup.attributes;
      if (!A.albedo.empty()) m.albedo[f] = A.albedo[t];
      if (!A.specular.empty()) m.specular[f] = A.specular[t];
      if (!A.sggx.empty()) m.sggx[f] = A.sggx[t];
      if (!A.coverage.empty()) m.coverage[f] = A.coverage[t];
    }
    for (auto h : m.om().fh_range(f)) {
      auto v = m.om().to_vertex_handle(h);
      OpenMesh::Vec2f uv(0.f, 0.f);
      if (hasUv) {
        for (int k = 0; k < 3; ++k)
          if (vh[k] == v) {
            int32_t ui = soup.corners[3 * t + k].uv;
            if (ui >= 0) uv = soup.uvs[ui];
          }
      }
      m.editOm().set_texcoord2D(h, uv);
    }
  }
  st.facesOut = m.om().n_faces();
  st.verticesOut = m.om().n_vertices();
  // Built by addTriangle alone, faces in order (a refused add_face changes nothing): canonical.
  m.markConnectivityCanonical();
  return m;
}

}  // namespace lodgraph::io
