// Example plugin: TransformMesh — uniform scale, rotation about +Z and translation of a mesh
// (e.g. an asset authored in centimetres into a metre-based pipeline). Built by CMake into
// build/plugins/transform.so; load it with `lodgraph --plugin build/plugins/transform.so run ...`
// or LODGRAPH_PLUGIN_PATH. Per-face world-space SGGX matrices are rotated along with the geometry
// (S' = R S Rᵀ, invariant under uniform scale and translation), so reflectance stays consistent.
#include <cmath>

#include "lodgraph/data/mesh.hpp"
#include "lodgraph/plugin.hpp"

using namespace lodgraph;

namespace {

void compute(ComputeContext& c) {
  auto in = c.requireInput<Mesh>("mesh");
  double s = c.getFloat("scale");
  double a = c.getFloat("rotate_z") * M_PI / 180.0;
  auto t = c.params().at("translate");
  OpenMesh::Vec3d tr(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
  double ca = std::cos(a), sa = std::sin(a);
  auto m = std::make_shared<Mesh>(*in);  // shares the input's topology until editOm()
  TriMesh& om = m->editOm();              // positions change: this mesh gets its own topology
  for (auto v : om.vertices()) {
    auto p = om.point(v);
    om.set_point(v, OpenMesh::Vec3d(s * (ca * p[0] - sa * p[1]), s * (sa * p[0] + ca * p[1]), s * p[2]) + tr);
  }
  double R[3][3] = {{ca, -sa, 0}, {sa, ca, 0}, {0, 0, 1}};
  for (auto f : om.faces()) {
    Sggx& g = m->sggx[f];  // per-face attribute column
    double S[3][3] = {{g[kSxx], g[kSxy], g[kSxz]}, {g[kSxy], g[kSyy], g[kSyz]}, {g[kSxz], g[kSyz], g[kSzz]}};
    double RS[3][3] = {}, O[3][3] = {};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) RS[i][j] += R[i][k] * S[k][j];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) O[i][j] += RS[i][k] * R[j][k];
    g = {float(O[0][0]), float(O[1][1]), float(O[2][2]), float(O[0][1]), float(O[0][2]), float(O[1][2])};
  }
  c.output("mesh", std::shared_ptr<const Mesh>(m));
}

void registerTransform(NodeRegistry& r) {
  NodeType t;
  t.name = "TransformMesh";
  t.version = 1;
  t.category = "mesh";
  t.doc = "Scales uniformly, rotates about +Z, then translates a mesh; rotates the per-face SGGX matrices "
          "accordingly (example plugin).";
  t.inputs = {{"mesh", "Mesh", "input mesh"}};
  t.outputs = {{"mesh", "Mesh", "transformed mesh"}};
  t.params = {floatParam("scale", 1.0, 0.0, 1e12, "", "uniform scale factor (> 0), e.g. 0.01 for cm to m", true),
              floatParam("rotate_z", 0.0, -360.0, 360.0, "degrees", "rotation about +Z (right-handed)"),
              ParamSpec{"translate", ParamType::Vec3, Json::array({0.0, 0.0, 0.0}), -INFINITY, INFINITY, false, {}, "world units",
                        "translation applied after scale and rotation"}};
  t.compute = compute;
  r.add(std::move(t));
}

}  // namespace

LODGRAPH_PLUGIN(registerTransform)
