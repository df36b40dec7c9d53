// Test-only node types, built as a plugin so both the test executables and the CLI can load them.
// Each node counts its computes in a file named by $LODGRAPH_TEST_COUNTS (one line per compute),
// so a test can tell which nodes ran even across processes.
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <thread>

#include "lodgraph/data/files.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/plugin.hpp"

using namespace lodgraph;

namespace {

void count(const std::string& id) {
  static std::mutex m;
  std::lock_guard<std::mutex> lock(m);
  if (const char* f = std::getenv("LODGRAPH_TEST_COUNTS")) {
    std::ofstream out(f, std::ios::app);
    out << id << "\n";
  }
}

std::shared_ptr<const Table> table(double v) {
  auto t = std::make_shared<Table>();
  t->data["value"] = v;
  return t;
}

void registerAll(NodeRegistry& r) {
  {
    NodeType t;
    t.name = "TestNumber";
    t.category = "test";
    t.doc = "Outputs a number.";
    t.outputs = {{"out", "Table", "the number"}};
    t.params = {floatParam("value", 1.0, -1e9, 1e9, "", "the number"),
                intParam("delay_ms", 0, 0, 60000, "ms", "sleep before finishing (with cancellation checks)")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      for (int64_t k = 0; k < c.getInt("delay_ms"); k += 10) {
        c.interrupter().checkpoint(float(k) / float(c.getInt("delay_ms")));
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      c.output("out", table(c.getFloat("value")));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestAdd";
    t.category = "test";
    t.doc = "Outputs scale * (a + b).";
    t.inputs = {{"a", "Table", "first"}, {"b", "Table", "second", true}};
    t.outputs = {{"out", "Table", "sum"}};
    t.params = {floatParam("scale", 1.0, -1e9, 1e9, "", "factor"),
                boolParam("fail", false, "throw an InputError")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      if (c.getBool("fail")) throw InputError("deliberate failure", "input.txt:3");
      double a = c.requireInput<Table>("a")->data["value"].get<double>();
      auto b = c.input<Table>("b");
      double s = a + (b ? b->data["value"].get<double>() : 0.0);
      c.output("out", table(c.getFloat("scale") * s));
    };
    r.add(t);
  }
  {  // TestAdd with the memory cache policy (outputs never written to the disk cache)
    NodeType t = *r.find("TestAdd");
    t.name = "TestAddMemory";
    t.doc = "Outputs scale * (a + b); outputs kept in memory only.";
    t.cachePolicy = CachePolicy::Memory;
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestSign";
    t.category = "test";
    t.doc = "Outputs the sign of its input (for early-cutoff tests).";
    t.inputs = {{"a", "Table", "input"}};
    t.outputs = {{"out", "Table", "sign"}};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      double a = c.requireInput<Table>("a")->data["value"].get<double>();
      c.output("out", table(a > 0 ? 1.0 : a < 0 ? -1.0 : 0.0));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestReadFile";
    t.category = "test";
    t.doc = "Outputs the byte length of a file (its contents are part of the key).";
    t.outputs = {{"out", "Table", "length"}};
    t.params = {fileParam("path", nullptr, "file to read")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      // $LODGRAPH_TEST_EDIT_DURING_COMPUTE = new contents: written to the file first, as an editor saving it while
      // the node runs (after its key was computed from the old contents).
      if (const char* edit = std::getenv("LODGRAPH_TEST_EDIT_DURING_COMPUTE")) {
        std::ofstream out(c.getString("path"), std::ios::binary | std::ios::trunc);
        out << edit;
      }
      std::ifstream in(c.getString("path"), std::ios::binary);
      std::string s((std::istreambuf_iterator<char>(in)), {});
      c.output("out", table(double(s.size())));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestItems";
    t.category = "test";
    t.doc = "Sums `count` items computed through the per-item cache; item j is 10 j, item 0 also adds `salt`. "
            "Each computed item appends 'ID#j' to $LODGRAPH_TEST_COUNTS.";
    t.outputs = {{"out", "Table", "sum of the items"}};
    t.params = {intParam("count", 4, 1, 1000, "", "items"), intParam("salt", 0, -1000, 1000, "", "changes item 0")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      double sum = 0;
      for (int64_t j = 0; j < c.getInt("count"); ++j) {
        int64_t v = 10 * j + (j == 0 ? c.getInt("salt") : 0);
        Hasher h;
        h.add(uint64_t(j)).add(v);
        std::vector<uint8_t> bytes = c.cachedItem(h.digest(), [&] {
          count(c.nodeId() + "#" + std::to_string(j));
          std::vector<uint8_t> b(sizeof v);
          std::memcpy(b.data(), &v, sizeof v);
          return b;
        });
        if (bytes.size() != sizeof v) throw ComputeError("item of the wrong size");
        int64_t got;
        std::memcpy(&got, bytes.data(), sizeof got);
        sum += double(got);
      }
      c.output("out", table(sum));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestWrite";
    t.category = "test";
    t.doc = "Writes its input's value as text to a file.";
    t.inputs = {{"a", "Table", "value"}};
    t.outputs = {{"files", "Files", "the file"}};
    t.params = {pathParam("path", nullptr, "destination")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      auto fs = std::make_shared<FileSet>();
      fs->files.push_back({c.getString("path"), c.requireInput<Table>("a")->data.dump() + "\n"});
      c.output("files", std::shared_ptr<const FileSet>(fs));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestGrid";
    t.category = "test";
    t.doc = "Outputs an n x n grid mesh with per-face attributes set from the face index.";
    t.outputs = {{"mesh", "Mesh", "grid"}};
    t.params = {intParam("n", 4, 1, 1000, "", "cells per side")};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      int n = int(c.getInt("n"));
      auto m = std::make_shared<Mesh>();
      std::vector<TriMesh::VertexHandle> v;
      for (int y = 0; y <= n; ++y)
        for (int x = 0; x <= n; ++x) v.push_back(m->editOm().add_vertex({double(x), double(y), 0.0}));
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          auto a = v[y * (n + 1) + x], b = v[y * (n + 1) + x + 1], cc = v[(y + 1) * (n + 1) + x + 1], d = v[(y + 1) * (n + 1) + x];
          for (auto f : {m->addTriangle(a, b, cc), m->addTriangle(a, cc, d)}) {
            float k = float(f.idx());
            m->albedo[f] = {k, k + 0.5f, 1.f};
            m->coverage[f] = 1.f / (1.f + k);
            m->sggx[f] = {1, 2, 3, 0.1f * k, 0.2f, 0.3f};
            for (auto h : m->om().fh_range(f)) m->editOm().set_texcoord2D(h, {float(x) / n, float(y) / n});
          }
        }
      c.output("mesh", std::shared_ptr<const Mesh>(m));
    };
    r.add(t);
  }
  {
    NodeType t;
    t.name = "TestMeshArea";
    t.category = "test";
    t.doc = "Outputs a mesh's total area.";
    t.inputs = {{"mesh", "Mesh", "mesh"}};
    t.outputs = {{"out", "Table", "area"}};
    t.compute = [](ComputeContext& c) {
      count(c.nodeId());
      auto m = c.requireInput<Mesh>("mesh");
      double a = 0;
      for (auto f : m->om().faces()) a += m->faceArea(f);
      c.output("out", table(a));
    };
    r.add(t);
  }
}

}  // namespace

LODGRAPH_PLUGIN(registerAll)
