// Density fit and attribute aggregation for the voxelizer: paper Sec. 5.4 (density from Pocc with
// microflakes/SGGX) and Sec. 5.2 (attributes of the hits, each weighted equally). See density_fit.hpp.
#include <atomic>
#include <cstring>
#include "voxel/density_fit.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include "lodgraph/error.hpp"

namespace lodgraph {
const char* versionString();  // graph/src/version.cpp (declared in lodgraph/lodgraph.hpp)
}

namespace lodgraph::voxel {

namespace {
// Gauss-Legendre nodes/weights on [a, b].
void gaussLegendre(int n, double a, double b, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0);
  w.assign(n, 0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), pp = 0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1, p2 = 0;
      for (int j = 1; j <= n; ++j) {
        double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j - 1) * z * p2 - (j - 1.0) * p3) / j;
      }
      pp = n * (z * p1 - p2) / (z * z - 1);
      double z1 = z;
      z = z1 - p1 / pp;
      if (std::abs(z - z1) < 1e-15) break;
    }
    x[i] = 0.5 * (a + b) - 0.5 * (b - a) * z;
    w[i] = (b - a) / ((1 - z * z) * pp * pp);
  }
}
}  // namespace

void eigenSym3(const std::array<double, 6>& S, std::array<double, 3>& ev, std::array<std::array<double, 3>, 3>& V) {
  double A[3][3] = {{S[0], S[3], S[4]}, {S[3], S[1], S[5]}, {S[4], S[5], S[2]}};
  double Q[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = A[0][1] * A[0][1] + A[0][2] * A[0][2] + A[1][2] * A[1][2];
    double diag = A[0][0] * A[0][0] + A[1][1] * A[1][1] + A[2][2] * A[2][2];
    if (off <= 1e-30 * std::max(diag, 1e-300)) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (A[p][q] == 0) continue;
        double theta = (A[q][q] - A[p][p]) / (2 * A[p][q]);
        double t = (theta >= 0 ? 1 : -1) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 3; ++k) {  // A = Jᵀ A J
          double akp = A[k][p], akq = A[k][q];
          A[k][p] = c * akp - s * akq;
          A[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {
          double apk = A[p][k], aqk = A[q][k];
          A[p][k] = c * apk - s * aqk;
          A[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {
          double qkp = Q[k][p], qkq = Q[k][q];
          Q[k][p] = c * qkp - s * qkq;
          Q[k][q] = s * qkp + c * qkq;
        }
      }
  }
  int idx[3] = {0, 1, 2};
  std::sort(idx, idx + 3, [&](int a, int b) { return A[a][a] < A[b][b]; });
  for (int i = 0; i < 3; ++i) {
    ev[i] = A[idx[i]][idx[i]];
    for (int k = 0; k < 3; ++k) V[k][i] = Q[k][idx[i]];
  }
}

OctantQuadrature::OctantQuadrature(int n, double maxRhoL) : order(n) {
  if (n < 2 || n > 256) throw std::invalid_argument("quadrature order must be in [2, 256]");
  std::vector<double> mu, wmu, ph, wph;
  // μ = cos θ: composite Gauss-Legendre on geometrically graded panels [0, 1/64, 1/16, 1/4, 1]
  // ((order+1)/2 nodes each): exp(−a σ) of a dense flat-ish voxel varies near the equator μ = 0 on a
  // scale 1/a, with a = ρ l up to the saturation cap of a flat S = n nᵀ (about 2·rays). The first panel is
  // split by 4 until it is at most 5/maxRhoL wide (none below maxRhoL = 320: the panels above).
  std::vector<double> bps = {1.0 / 64, 1.0 / 16, 1.0 / 4, 1.0};
  while (maxRhoL * bps.front() > 5.0 && bps.front() > 1e-9) bps.insert(bps.begin(), bps.front() / 4);
  bps.insert(bps.begin(), 0.0);
  finestPanel = bps[1];
  const int m = std::max(2, (n + 1) / 2);
  for (size_t pnl = 0; pnl + 1 < bps.size(); ++pnl) {
    std::vector<double> x, wx;
    gaussLegendre(m, bps[pnl], bps[pnl + 1], x, wx);
    mu.insert(mu.end(), x.begin(), x.end());
    wmu.insert(wmu.end(), wx.begin(), wx.end());
  }
  gaussLegendre(n, 0.0, M_PI / 2, ph, wph);
  for (size_t i = 0; i < mu.size(); ++i)
    for (int j = 0; j < n; ++j) {
      double s2 = 1 - mu[i] * mu[i];
      x2.push_back(s2 * std::cos(ph[j]) * std::cos(ph[j]));
      y2.push_back(s2 * std::sin(ph[j]) * std::sin(ph[j]));
      z2.push_back(mu[i] * mu[i]);
      w.push_back(wmu[i] * wph[j] / (M_PI / 2));
    }
}

namespace {
// σ at the quadrature nodes for eigenvalues λ0 <= λ1 <= λ2 (pole on λ2).
void sigmas(const std::array<double, 3>& ev, const OctantQuadrature& q, std::vector<double>& sig) {
  sig.resize(q.w.size());
  double l0 = std::max(ev[0], 0.0), l1 = std::max(ev[1], 0.0), l2 = std::max(ev[2], 0.0);
  for (size_t k = 0; k < q.w.size(); ++k) sig[k] = std::sqrt(l0 * q.x2[k] + l1 * q.y2[k] + l2 * q.z2[k]);
}
}  // namespace

double transmittance(const std::array<double, 6>& S, double rhoL, const OctantQuadrature& q) {
  std::array<double, 3> ev;
  std::array<std::array<double, 3>, 3> V;
  eigenSym3(S, ev, V);
  std::vector<double> sig;
  sigmas(ev, q, sig);
  double f = 0;
  for (size_t k = 0; k < sig.size(); ++k) f += q.w[k] * std::exp(-rhoL * sig[k]);
  return f;
}

DensityFit fitDensity(double pocc, const std::array<double, 6>& S0, double l, const OctantQuadrature& q) {
  DensityFit out;
  std::array<double, 6> S = S0;
  std::array<double, 3> ev;
  std::array<std::array<double, 3>, 3> V;
  eigenSym3(S, ev, V);
  double emax = ev[2];
  if (!(emax > 1e-12) || !std::isfinite(emax)) {  // degenerate mean (no orientation): isotropic
    S = {1, 1, 1, 0, 0, 0};
    ev = {1, 1, 1};
    emax = 1;
  }
  for (auto& s : S) s /= emax;
  for (auto& e : ev) e /= emax;
  for (int k = 0; k < 6; ++k) out.S[k] = float(S[k]);
  if (!(pocc > 0)) return out;
  if (!(pocc < 1)) throw ComputeError("density fit: Pocc must be < 1 (apply the saturation cap first)");
  static thread_local std::vector<double> sig;
  sigmas(ev, q, sig);
  double sbar = 0, wzero = 0;
  for (size_t k = 0; k < sig.size(); ++k) {
    sbar += q.w[k] * sig[k];
    if (sig[k] <= 0) wzero += q.w[k];
  }
  if (pocc >= 1 - wzero) throw ComputeError("density fit: Pocc unreachable for this SGGX matrix");
  auto eval = [&](double a, double& g, double& dg) {
    double f = 0, df = 0;
    for (size_t k = 0; k < sig.size(); ++k) {
      double e = q.w[k] * std::exp(-a * sig[k]);
      f += e;
      df += sig[k] * e;
    }
    g = 1 - f - pocc;  // increasing, concave in a = ρ l
    dg = df;
  };
  double a = -std::log1p(-pocc) / sbar;  // Jensen: g(a0) <= 0, a lower bound of the root
  double lo = a, hi = 2 * a + 1e-12, g, dg;
  for (int i = 0; i < 200; ++i) {
    eval(hi, g, dg);
    if (g >= 0) break;
    lo = hi;
    hi *= 2;
  }
  int it = 0;
  for (; it < 100; ++it) {
    eval(a, g, dg);
    if (g == 0) break;
    if (g < 0) lo = std::max(lo, a);
    else hi = std::min(hi, a);
    double next = dg > 0 ? a - g / dg : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);  // bisection safeguard
    if (std::abs(next - a) <= 1e-13 * std::max(a, 1e-300)) {
      a = next;
      break;
    }
    a = next;
  }
  out.iterations = it;
  out.density = a / l;
  return out;
}

FaceAttributes FaceAttributes::fromMesh(const Mesh& m) {
  FaceAttributes fa;
  size_t n = m.faceCount();
  fa.albedo.resize(n);
  fa.specular.resize(n);
  fa.sggx.resize(n);
  for (auto f : m.om().faces()) {
    fa.albedo[f.idx()] = m.albedo[f];
    fa.specular[f.idx()] = m.specular[f];
    fa.sggx[f.idx()] = m.sggx[f];
  }
  fa.colorSpace = m.colorSpace;
  return fa;
}

std::vector<VoxelAttributes> aggregateHits(const VoxelHits& h, const FaceAttributes& fa, const AggregateParams& p,
                                           Interrupter& intr, const ItemCache* cache) {
  if (h.faceCount != fa.albedo.size())
    throw InputError("voxel hits refer to a mesh with " + std::to_string(h.faceCount) + " faces, but the attribute mesh has " +
                     std::to_string(fa.albedo.size()));
  uint32_t maxRays = 1;
  for (uint16_t r : h.rays) maxRays = std::max<uint32_t>(maxRays, r);
  const OctantQuadrature q(p.quadratureOrder, 2.0 * maxRays);  // capped Pocc: a = ρ l up to ~2·rays (flat S)
  std::vector<VoxelAttributes> out(h.voxelCount());
  const size_t n = h.voxelCount();
  // Pass 1 (cheap): equal-weight means of the first-hit attributes, and Pocc.
  tbb::parallel_for(size_t(0), n, [&](size_t v) {
    VoxelAttributes& a = out[v];
    a.coord = h.coords[v];
    double total = 0;
    for (uint32_t k = h.begin[v]; k < h.begin[v + 1]; ++k) {
      uint32_t f = h.faces[k];
      double c = h.counts[k];
      total += c;
      for (int i = 0; i < 3; ++i) {
        a.albedo[i] += c * fa.albedo[f][i];
        a.specular[i] += c * fa.specular[f][i];
      }
      for (int i = 0; i < 6; ++i) a.sggxMean[i] += c * fa.sggx[f][i];
    }
    for (auto& x : a.albedo) x /= total;
    for (auto& x : a.specular) x /= total;
    for (auto& x : a.sggxMean) x /= total;
    a.pocc = double(h.hits[v]) / double(h.rays[v]);
  });
  // Pass 2 (costly): the density fits, per block of voxels; with a cache, a block whose inputs (capped
  // Pocc, mean SGGX, ray length, quadrature) are unchanged is loaded instead of fitted.
  const size_t kBlock = std::max<size_t>(1, p.fitBlock);
  constexpr size_t kRecord = sizeof(double) + sizeof(int32_t);  // density, iterations
  const size_t blocks = (n + kBlock - 1) / kBlock;
  std::atomic<size_t> done{0};
  tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
    const size_t v0 = b * kBlock, v1 = std::min(n, v0 + kBlock);
    auto fitBlock = [&] {
      std::vector<uint8_t> bytes((v1 - v0) * kRecord);
      for (size_t v = v0; v < v1; ++v) {
        VoxelAttributes& a = out[v];
        a.fit = fitDensity(std::min(a.pocc, poccCap(h.rays[v])), a.sggxMean, h.voxelSize, q);
        int32_t it = a.fit.iterations;
        std::memcpy(&bytes[(v - v0) * kRecord], &a.fit.density, sizeof(double));
        std::memcpy(&bytes[(v - v0) * kRecord + sizeof(double)], &it, sizeof it);
      }
      return bytes;
    };
    if (!cache) {
      fitBlock();
    } else {
      Hasher key;
      key.add(std::string_view("density-fit-block-v1")).add(int64_t(p.quadratureOrder)).add(h.voxelSize);
      if (q.finestPanel < 1.0 / 64) key.add(q.finestPanel);  // the extra panels of high ray counts
      for (size_t v = v0; v < v1; ++v) {
        key.add(std::min(out[v].pocc, poccCap(h.rays[v])));
        for (double x : out[v].sggxMean) key.add(x);
      }
      bool fitted = false;
      std::vector<uint8_t> bytes = (*cache)(key.digest(), [&] {
        fitted = true;
        return fitBlock();
      });
      if (bytes.size() != (v1 - v0) * kRecord) throw ComputeError("density fit cache item of the wrong size");
      if (!fitted)
        for (size_t v = v0; v < v1; ++v) {
          VoxelAttributes& a = out[v];
          a.fit = fitDensity(0.0, a.sggxMean, h.voxelSize, q);  // the normalised S only (no solve)
          int32_t it;
          std::memcpy(&a.fit.density, &bytes[(v - v0) * kRecord], sizeof(double));
          std::memcpy(&it, &bytes[(v - v0) * kRecord + sizeof(double)], sizeof it);
          a.fit.iterations = it;
        }
    }
    size_t d = done.fetch_add(v1 - v0) + (v1 - v0);
    intr.checkpoint(float(d) / float(std::max<size_t>(n, 1)));
  });
  intr.checkpoint(1.f);
  return out;
}

std::shared_ptr<Volume> buildVolume(const VoxelHits& h, const std::vector<VoxelAttributes>& attrs,
                                    const AggregateParams& p, const std::string& colorSpace, int resolution) {
  ensureOpenVdbInitialized();
  auto xf = openvdb::math::Transform::createLinearTransform(h.voxelSize);
  // Voxel i's centre is origin + (i + 1/2)·r: VDB puts index-space integer i at the voxel centre.
  xf->postTranslate(openvdb::Vec3d(h.origin[0] + 0.5 * h.voxelSize, h.origin[1] + 0.5 * h.voxelSize,
                                   h.origin[2] + 0.5 * h.voxelSize));
  auto density = openvdb::FloatGrid::create(0.f);
  auto albedo = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto spec = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto diag = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  auto offd = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
  {
    auto da = density->getAccessor();
    auto aa = albedo->getAccessor();
    auto sa = spec->getAccessor();
    auto ga = diag->getAccessor();
    auto oa = offd->getAccessor();
    for (const auto& a : attrs) {
      openvdb::Coord c(a.coord[0], a.coord[1], a.coord[2]);
      da.setValue(c, float(a.fit.density));
      aa.setValue(c, openvdb::Vec3s(float(a.albedo[0]), float(a.albedo[1]), float(a.albedo[2])));
      sa.setValue(c, openvdb::Vec3s(float(a.specular[0]), float(a.specular[1]), float(a.specular[2])));
      ga.setValue(c, openvdb::Vec3s(a.fit.S[0], a.fit.S[1], a.fit.S[2]));
      oa.setValue(c, openvdb::Vec3s(a.fit.S[3], a.fit.S[4], a.fit.S[5]));
    }
  }
  auto v = std::make_shared<Volume>();
  auto add = [&](openvdb::GridBase::Ptr g, const char* name, openvdb::GridClass cls) {
    g->setName(name);
    g->setTransform(xf->copy());
    g->setGridClass(cls);
    v->grids.push_back(g);
  };
  add(density, "density", openvdb::GRID_FOG_VOLUME);
  add(albedo, "albedo", openvdb::GRID_UNKNOWN);
  if (p.writeColor) add(albedo->deepCopy(), "color", openvdb::GRID_UNKNOWN);
  add(spec, "specular_albedo", openvdb::GRID_UNKNOWN);
  add(diag, "sggx_diag", openvdb::GRID_UNKNOWN);
  add(offd, "sggx_offdiag", openvdb::GRID_UNKNOWN);
  for (auto& g : v->grids)
    if (g->getName() != "density") g->setVectorType(openvdb::VEC_INVARIANT);
  v->metadata = {{"color_space", colorSpace},
                 {"lod", p.lod},
                 {"resolution", resolution},
                 {"voxel_size", h.voxelSize},
                 {"origin", nlohmann::json::array({h.origin[0], h.origin[1], h.origin[2]})},
                 {"rays_per_voxel", int64_t(h.raysPerVoxel)},
                 {"seed", int64_t(h.seed)},
                 {"sampling", h.sampling},
                 {"lodgraph_version", std::string(versionString())}};
  return v;
}

nlohmann::json volumeStats(const VoxelHits& h, const Volume& v, int resolution, size_t vdbBytes) {
  int indexBytes = resolution <= 256 ? 3 : (resolution <= 65536 ? 6 : 12);
  size_t n = v.voxelCount();
  return {{"voxels", n},
          {"rays", h.raysCast},
          {"rays_per_voxel", h.raysPerVoxel},
          {"resolution", resolution},
          {"voxel_size", h.voxelSize},
          {"vdb_bytes", vdbBytes},
          {"compact_bytes", n * size_t(16 + indexBytes)},
          {"compact_index_bytes_per_voxel", indexBytes},
          {"hits_record_entries", h.faces.size()}};
}

}  // namespace lodgraph::voxel
