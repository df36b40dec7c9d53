#include "util/MeshInfo.hpp"

#include <map>

namespace lodgraph {

nlohmann::json meshInfo(const Mesh& m) {
  nlohmann::json j;
  const TriMesh& om = m.om();
  double area = 0, macroArea = 0;
  size_t macro = 0;
  std::map<int, size_t> perMat;
  for (auto f : om.faces()) {
    double a = m.faceArea(f);
    area += a;
    if (m.macro[f]) {
      ++macro;
      macroArea += a;
    }
    ++perMat[m.material[f]];
  }
  size_t boundary = 0;
  for (auto e : om.edges()) boundary += om.is_boundary(e);
  auto [lo, hi] = m.bounds();
  j["faces"] = om.n_faces();
  j["vertices"] = om.n_vertices();
  j["edges"] = om.n_edges();
  j["boundary_edges"] = boundary;
  j["area"] = area;
  j["macro_faces"] = macro;
  j["macro_area"] = macroArea;
  j["bounds_min"] = {lo[0], lo[1], lo[2]};
  j["bounds_max"] = {hi[0], hi[1], hi[2]};
  j["color_space"] = m.colorSpace;
  nlohmann::json mats = nlohmann::json::array();
  for (auto& [id, n] : perMat)
    mats.push_back({{"material", id < 0 || id >= int(m.materials.size()) ? std::string("(none)") : m.materials[id].name},
                    {"faces", n}});
  j["materials"] = mats;
  return j;
}

NodeType makeMeshInfoNodeType() {
  NodeType t;
  t.name = "MeshInfo";
  t.version = 1;
  t.category = "util";
  t.doc = "Statistics of a mesh: face/vertex/edge counts, boundary edges, total and macro-surface area, bounds, "
          "faces per material.";
  t.inputs = {{"mesh", "Mesh", "the mesh to describe"}};
  t.outputs = {{"info", "Table", "the statistics"}};
  t.compute = [](ComputeContext& c) {
    auto m = c.requireInput<Mesh>("mesh");
    auto tab = std::make_shared<Table>();
    tab->data = meshInfo(*m);
    c.output("info", std::shared_ptr<const Table>(tab));
  };
  return t;
}

static const bool kRegistered = registerNode(makeMeshInfoNodeType());

}  // namespace lodgraph
