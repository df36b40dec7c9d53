#include "asset/GenerateTree.hpp"

#include <cmath>
#include <sstream>

#include "common/preview.hpp"
#include "lodgraph/data/image.hpp"

namespace lodgraph {

namespace {

struct Rng {  // splitmix64: deterministic, platform independent
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double range(double a, double b) { return a + (b - a) * uniform(); }
};

using V3 = OpenMesh::Vec3d;

struct Obj {
  std::ostringstream v, vt, f;
  int nv = 0, nvt = 0;
  int vert(const V3& p) {
    v << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    return ++nv;
  }
  int uv(double s, double t) {
    vt << "vt " << s << " " << t << "\n";
    return ++nvt;
  }
  void tri(int a, int ta, int b, int tb, int c, int tc) {
    f << "f " << a << "/" << ta << " " << b << "/" << tb << " " << c << "/" << tc << "\n";
  }
};

V3 anyPerp(const V3& d) {
  V3 a = std::fabs(d[2]) < 0.9 ? V3(0, 0, 1) : V3(1, 0, 0);
  return OpenMesh::cross(d, a).normalized();
}

// A tapered open tube along a polyline; UVs wrap around (seam duplicated) and run along the length.
void tube(Obj& o, const std::vector<V3>& c, const std::vector<double>& r, int sides) {
  std::vector<int> ids;
  std::vector<int> uvs;
  V3 t0 = (c[1] - c[0]).normalized();
  V3 u = anyPerp(t0);
  double len = 0;
  for (size_t j = 0; j < c.size(); ++j) {
    V3 t = (j + 1 < c.size() ? c[j + 1] - c[j] : c[j] - c[j - 1]).normalized();
    u = (u - t * OpenMesh::dot(u, t)).normalized();  // parallel transport
    V3 w = OpenMesh::cross(t, u);
    if (j) len += (c[j] - c[j - 1]).norm();
    for (int s = 0; s <= sides; ++s) {
      double a = 2 * M_PI * s / sides;
      if (s < sides) ids.push_back(o.vert(c[j] + (u * std::cos(a) + w * std::sin(a)) * r[j]));
      uvs.push_back(o.uv(double(s) / sides * 2.0, len * 1.5));  // repeats: UVs exceed [0,1]
    }
  }
  for (size_t j = 0; j + 1 < c.size(); ++j)
    for (int s = 0; s < sides; ++s) {
      int s1 = (s + 1) % sides;
      int a = ids[j * sides + s], b = ids[j * sides + s1], cc = ids[(j + 1) * sides + s1], d = ids[(j + 1) * sides + s];
      int ta = uvs[j * (sides + 1) + s], tb = uvs[j * (sides + 1) + s + 1], tc = uvs[(j + 1) * (sides + 1) + s + 1],
          td = uvs[(j + 1) * (sides + 1) + s];
      o.tri(a, ta, b, tb, cc, tc);
      o.tri(a, ta, cc, tc, d, td);
    }
}

std::vector<V3> bentLine(const V3& start, V3 dir, double length, int segments, Rng& rng, double bend) {
  std::vector<V3> pts{start};
  V3 p = start;
  for (int i = 0; i < segments; ++i) {
    dir = (dir + V3(rng.range(-bend, bend), rng.range(-bend, bend), rng.range(-bend, bend) * 0.5 + bend * 0.3)).normalized();
    p += dir * (length / segments);
    pts.push_back(p);
  }
  return pts;
}

Image leafTexture(int n) {
  Image im;
  im.width = im.height = n;
  im.channels = 4;
  im.channelNames = {"R", "G", "B", "A"};
  im.pixels.assign(size_t(n) * n * 4, 0.f);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double u = (x + 0.5) / n, v = (y + 0.5) / n;  // leaf along u, pointed ellipse
      double half = 0.42 * std::sin(M_PI * u);     // half-width at u
      bool in = std::fabs(v - 0.5) < half && u > 0.02 && u < 0.98;
      bool rib = std::fabs(v - 0.5) < 0.015;
      float g = float(0.35 + 0.25 * u);
      im.at(x, y, 0) = rib ? 0.45f : 0.10f + 0.05f * float(u);
      im.at(x, y, 1) = rib ? 0.55f : g;
      im.at(x, y, 2) = rib ? 0.20f : 0.08f;
      im.at(x, y, 3) = in ? 1.f : 0.f;
    }
  return im;
}

Image barkTexture(int n) {
  Image im;
  im.width = im.height = n;
  im.channels = 3;
  im.channelNames = {"R", "G", "B"};
  im.pixels.resize(size_t(n) * n * 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double s = 0.5 + 0.5 * std::sin(2 * M_PI * (x * 6.0 / n + 0.3 * std::sin(2 * M_PI * y * 2.0 / n)));
      float k = float(0.25 + 0.2 * s);
      im.at(x, y, 0) = k;
      im.at(x, y, 1) = k * 0.75f;
      im.at(x, y, 2) = k * 0.5f;
    }
  return im;
}

}  // namespace

FileSet generateTree(const TreeParams& P, const std::string& dir) {
  Rng rng{P.seed * 0x2545F4914F6CDD1DULL + 1};
  Obj bark, leaves, ground;
  // Trunk.
  double H = P.height, R0 = 0.045 * H;
  auto trunk = bentLine(V3(0, 0, 0), V3(0, 0, 1), H, 12, rng, 0.04);
  std::vector<double> tr;
  for (size_t j = 0; j < trunk.size(); ++j) tr.push_back(R0 * (1.0 - 0.75 * double(j) / (trunk.size() - 1)));
  tube(bark, trunk, tr, 10);
  std::vector<std::pair<std::vector<V3>, double>> twigs;
  for (int b = 0; b < P.branches; ++b) {
    double h = 0.35 + 0.55 * (b + rng.uniform() * 0.5) / P.branches;
    size_t j = std::min(trunk.size() - 2, size_t(h * (trunk.size() - 1)));
    double az = 2 * M_PI * (b * 0.618034 + rng.uniform() * 0.1);
    V3 d = V3(std::cos(az), std::sin(az), 0.6 + rng.uniform() * 0.4).normalized();
    double len = H * (0.45 - 0.2 * h) * rng.range(0.8, 1.2);
    auto br = bentLine(trunk[j], d, len, 6, rng, 0.12);
    double r0 = tr[j] * 0.45;
    std::vector<double> rr;
    for (size_t k = 0; k < br.size(); ++k) rr.push_back(r0 * (1.0 - 0.8 * double(k) / (br.size() - 1)));
    tube(bark, br, rr, 6);
    for (int t = 0; t < P.twigs; ++t) {
      size_t k = 1 + size_t((br.size() - 2) * (t + 0.5) / P.twigs);
      V3 bd = (br[k + 1 < br.size() ? k + 1 : k] - br[k - 1]).normalized();
      V3 side = anyPerp(bd) * (t % 2 ? 1.0 : -1.0);
      V3 td = (bd + side * 0.9 + V3(0, 0, 0.3)).normalized();
      auto tw = bentLine(br[k], td, len * 0.4 * rng.range(0.8, 1.2), 4, rng, 0.2);
      std::vector<double> trr;
      for (size_t q = 0; q < tw.size(); ++q) trr.push_back(rr[k] * 0.5 * (1.0 - 0.7 * double(q) / (tw.size() - 1)));
      tube(bark, tw, trr, 3);
      twigs.push_back({tw, trr[0]});
    }
  }
  // Leaves: single double-sided quads along each twig, pointing outwards.
  for (auto& [tw, r] : twigs)
    for (int l = 0; l < P.leavesPerTwig; ++l) {
      double s = (l + 0.5) / P.leavesPerTwig * (tw.size() - 1);
      size_t k = std::min(tw.size() - 2, size_t(s));
      double f = s - k;
      V3 p = tw[k] * (1 - f) + tw[k + 1] * f;
      V3 along = (tw[k + 1] - tw[k]).normalized();
      V3 out = (anyPerp(along) * std::cos(l * 2.4) + OpenMesh::cross(along, anyPerp(along)) * std::sin(l * 2.4)).normalized();
      V3 dir = (out + along * 0.5 + V3(0, 0, rng.range(-0.2, 0.3))).normalized();
      V3 wid = OpenMesh::cross(dir, V3(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 1)).normalized();
      double L = P.leafSize * rng.range(0.8, 1.2), W = L * 0.55;
      int a = leaves.vert(p - wid * (W / 2)), b = leaves.vert(p + dir * L - wid * (W / 2)), c = leaves.vert(p + dir * L + wid * (W / 2)),
          d = leaves.vert(p + wid * (W / 2));
      int ta = leaves.uv(0, 0), tb = leaves.uv(1, 0), tc = leaves.uv(1, 1), td = leaves.uv(0, 1);
      leaves.tri(a, ta, b, tb, c, tc);
      leaves.tri(a, ta, c, tc, d, td);
    }
  // Ground plate: a flat grid of cells well below the resolution of coarse LoDs.
  int cells = 16;
  double G = P.groundSize;
  std::vector<int> gv, gt;
  for (int y = 0; y <= cells; ++y)
    for (int x = 0; x <= cells; ++x) {
      gv.push_back(ground.vert(V3(-G / 2 + G * x / cells, -G / 2 + G * y / cells, 0.0)));
      gt.push_back(ground.uv(double(x) / cells, double(y) / cells));
    }
  for (int y = 0; y < cells; ++y)
    for (int x = 0; x < cells; ++x) {
      int i = y * (cells + 1) + x;
      ground.tri(gv[i], gt[i], gv[i + 1], gt[i + 1], gv[i + cells + 2], gt[i + cells + 2]);
      ground.tri(gv[i], gt[i], gv[i + cells + 2], gt[i + cells + 2], gv[i + cells + 1], gt[i + cells + 1]);
    }

  // Assemble one OBJ with three groups; vertex/uv indices are offset per part.
  std::ostringstream obj;
  obj << "# lodgraph GenerateTree seed " << P.seed << "\nmtllib " << P.name << ".mtl\n";
  auto emit = [&](Obj& part, const char* group, int vOff, int tOff) {
    obj << part.v.str() << part.vt.str() << "g " << group << "\nusemtl " << group << "\n";
    std::istringstream in(part.f.str());
    std::string line;
    while (std::getline(in, line)) {
      int a, ta, b, tb, c, tc;
      if (std::sscanf(line.c_str(), "f %d/%d %d/%d %d/%d", &a, &ta, &b, &tb, &c, &tc) == 6)
        obj << "f " << a + vOff << "/" << ta + tOff << " " << b + vOff << "/" << tb + tOff << " " << c + vOff << "/" << tc + tOff << "\n";
    }
  };
  emit(bark, "bark", 0, 0);
  emit(leaves, "leaves", bark.nv, bark.nvt);
  emit(ground, "ground", bark.nv + leaves.nv, bark.nvt + leaves.nvt);

  std::ostringstream mtl;
  mtl << "# lodgraph GenerateTree\n"
      << "newmtl bark\nKd 1 1 1\nKs 0.04 0.04 0.04\nPr 0.7\nmap_Kd " << P.name << "_bark.png\n\n"
      << "newmtl leaves\nKd 1 1 1\nKs 0.05 0.05 0.05\nPr 0.45\nmap_Kd " << P.name << "_leaf.png\nmap_d " << P.name << "_leaf.png\n\n"
      << "newmtl ground\nKd 0.32 0.27 0.2\nKs 0 0 0\nPr 0.9\n";
  FileSet fs;
  std::string base = dir.empty() ? P.name : dir + "/" + P.name;
  fs.files.push_back({base + ".obj", obj.str()});
  fs.files.push_back({base + ".mtl", mtl.str()});
  fs.files.push_back({base + "_bark.png", encodePng(barkTexture(P.textureSize), false)});
  fs.files.push_back({base + "_leaf.png", encodePng(leafTexture(P.textureSize), false)});
  return fs;
}

NodeType makeGenerateTreeNodeType() {
  NodeType t;
  t.name = "GenerateTree";
  t.version = 1;
  t.category = "asset";
  t.doc = "Writes lodgraph's deterministic procedural test tree (OBJ + MTL + RGBA leaf and bark PNGs): tapered trunk, "
          "two levels of open branch cylinders, alpha-textured leaf quads and a flat ground plate.";
  t.outputs = {{"files", "Files", "<dir>/<name>.obj, .mtl, _bark.png, _leaf.png"}};
  t.params = {pathParam("dir", nullptr, "output directory"),
              stringParam("name", "tree", "base file name"),
              intParam("seed", 1, 0, 4294967295.0, "", "random seed (any value gives a valid tree)"),
              floatParam("height", 4.0, 0.0, 1e6, "world units", "trunk height", true),
              intParam("branches", 9, 0, 64, "", "first-level branches"),
              intParam("twigs", 5, 0, 32, "", "second-level branches per branch"),
              intParam("leaves_per_twig", 16, 0, 200, "", "leaf quads per twig"),
              floatParam("leaf_size", 0.3, 0.0, 1e6, "world units", "leaf length", true),
              floatParam("ground_size", 8.0, 0.0, 1e6, "world units", "side of the square ground plate", true),
              intParam("texture_size", 256, 8, 4096, "pixels", "leaf and bark texture resolution")};
  t.compute = [](ComputeContext& c) {
    TreeParams p;
    p.seed = uint64_t(c.getInt("seed"));
    p.height = c.getFloat("height");
    p.branches = int(c.getInt("branches"));
    p.twigs = int(c.getInt("twigs"));
    p.leavesPerTwig = int(c.getInt("leaves_per_twig"));
    p.leafSize = c.getFloat("leaf_size");
    p.groundSize = c.getFloat("ground_size");
    p.textureSize = int(c.getInt("texture_size"));
    p.name = c.getString("name");
    c.output("files", std::make_shared<const FileSet>(generateTree(p, c.getString("dir"))));
  };
  return t;
}

static const bool kRegistered = registerNode(makeGenerateTreeNodeType());

}  // namespace lodgraph
