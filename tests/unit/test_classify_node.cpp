// Node ClassifyMacroSurfaces (Loubet & Neyret 2017, Sec. 3.1) driven through a minimal in-test
// ComputeContext: outputs agree with the pure function, only the `macro` property changes.
#include <map>

#include "classify/ClassifyMacroSurfaces.hpp"
#include "classify/MacroSurfaces.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/table.hpp"
#include "test_classify_support.hpp"
#include "test_support.hpp"

using namespace lodgraph;
using namespace lodgraph::classify_test;

namespace {

struct NullLog : NodeLog {
  std::vector<std::string> lines;
  void info(const std::string& m) override { lines.push_back(m); }
  void warn(const std::string& m) override { lines.push_back("warn: " + m); }
};

struct FakeContext : ComputeContext {
  std::string id = "classify";
  Json p;
  std::map<std::string, Value> in, out;
  Interrupter intr;
  NullLog lg;
  const std::string& nodeId() const override { return id; }
  const Json& params() const override { return p; }
  Value inputValue(const std::string& port) override {
    auto it = in.find(port);
    return it == in.end() ? Value{} : it->second;
  }
  void setOutput(const std::string& port, Value v) override { out[port] = std::move(v); }
  Interrupter& interrupter() override { return intr; }
  NodeLog& log() override { return lg; }
  int threads() const override { return 1; }
};

}  // namespace

TEST(ClassifyNode, OutputsMatchTheAlgorithm) {
  NodeType t = makeClassifyMacroSurfacesNodeType();
  ASSERT_NE(t.param("resolution"), nullptr);
  EXPECT_TRUE(t.param("resolution")->required());
  EXPECT_TRUE(t.param("resolution")->minExclusive);
  Tris s = icosphere(10.0, 3);
  s.append(cylinder(0.1, 5.0, 6, 30));
  auto mesh = std::make_shared<Mesh>(toMesh(s));
  // Distinct attributes that must pass through untouched.
  for (auto f : mesh->om().faces()) mesh->albedo[f] = {0.1f * float(f.idx() % 7), 0.5f, 0.25f};
  FakeContext ctx;
  ctx.p = {{"resolution", 1.0}};
  ctx.in["mesh"] = Value{ValueTypeRegistry::instance().find(typeid(Mesh)), mesh};
  t.compute(ctx);
  Interrupter intr;
  auto ref = classify::classifyMacroSurfaces(*mesh, 1.0, intr);
  auto out = ctx.out.at("mesh").as<Mesh>();
  ASSERT_EQ(out->faceCount(), mesh->faceCount());
  for (auto f : out->om().faces()) {
    EXPECT_EQ(out->macro[f], ref.macro[f.idx()]);
    EXPECT_EQ(out->albedo[f], mesh->albedo[f]);
  }
  auto flags = ctx.out.at("flags").as<FaceData>();
  auto comps = ctx.out.at("components").as<FaceData>();
  auto pieces = ctx.out.at("pieces").as<FaceData>();
  EXPECT_EQ(flags->name, "macro");
  ASSERT_EQ(flags->faceCount(), mesh->faceCount());
  ASSERT_EQ(comps->faceCount(), mesh->faceCount());
  ASSERT_EQ(pieces->faceCount(), mesh->faceCount());
  for (size_t f = 0; f < mesh->faceCount(); ++f) {
    EXPECT_EQ(flags->at(f), float(ref.macro[f]));
    EXPECT_EQ(comps->at(f), float(ref.components[f]));
    EXPECT_EQ(pieces->at(f), float(ref.piece[f]));
  }
  auto stats = ctx.out.at("stats").as<Table>();
  EXPECT_EQ(stats->data["faces"].get<size_t>(), mesh->faceCount());
  EXPECT_EQ(stats->data["macro_faces"].get<size_t>(), ref.macroFaces);
  EXPECT_EQ(stats->data["macro_faces"].get<size_t>(), s.t.size() - cylinder(0.1, 5.0, 6, 30).t.size());
  EXPECT_NEAR(stats->data["macro_percent"].get<double>(), 100.0 * ref.macroFaces / mesh->faceCount(), 1e-9);
  // Deterministic stats (no timings in the table: they go to the log).
  FakeContext ctx2;
  ctx2.p = ctx.p;
  ctx2.in = ctx.in;
  t.compute(ctx2);
  EXPECT_EQ(ctx2.out.at("stats").as<Table>()->data, stats->data);
  EXPECT_FALSE(ctx.lg.lines.empty());
}

TEST(ClassifyNode, MissingInputIsAnError) {
  NodeType t = makeClassifyMacroSurfacesNodeType();
  FakeContext ctx;
  ctx.p = {{"resolution", 1.0}};
  EXPECT_THROW(t.compute(ctx), InputError);
}
