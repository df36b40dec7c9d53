// Bad input through the real `lodgraph` binary (issue #9 part A): one table of generated bad inputs.
//
// Every case runs the CLI on files generated in a fresh temp dir and asserts the error contract of
// README "Exit codes" / "Errors":
//   - the documented exit code (1 usage, 2 invalid graph or input, 3 compute, 4 output);
//   - stderr (run with -q) holds exactly ONE line starting with "error: ", no hint or stack lines (other
//     lines may only be "warning: ..."); the error line names the file (file:line where the format has
//     lines) or the JSON pointer of the graph element at fault, plus the case's expected phrase;
//   - nothing half-written: the output dir is absent or empty, the cache dir holds no temp files and
//     every entry and record in it decodes (checksummed entries, JSON records).
// Cases expected to work (non-manifold edges, a million-face fan, resolution 1e30) assert exit 0 and
// their outputs instead.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include "common/image_check.hpp"
#include "lodgraph/cache.hpp"
#include "lodgraph/lodgraph.hpp"
#include "test_support.hpp"

using lodgraph::test::TempDir;
namespace fs = std::filesystem;

namespace {

using lodgraph::test::slurp;
using lodgraph::test::spit;

struct Result {
  int code;
  std::string out, err;
  double seconds;
};

Result runCli(const std::string& args, const std::string& dir) {
  std::string o = dir + "/stdout.txt", e = dir + "/stderr.txt";
  std::string cmd = std::string(LODGRAPH_CLI) + " " + args + " >" + o + " 2>" + e;
  auto t0 = std::chrono::steady_clock::now();
  int rc = std::system(cmd.c_str());
  double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(o), slurp(e), s};
}

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> r;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) r.push_back(l);
  return r;
}

// ---- generated inputs ---------------------------------------------------------------------------

const char* kTri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
const char* kQuadUv =
    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3 4/4\n";

// A graph reading a mesh and writing its MeshInfo (so a success writes out/info.json).
std::string readGraph(const std::string& mesh, const std::string& out, const std::string& extraParams = "") {
  return R"({"version": 1, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": ")" + mesh + "\"" + extraParams + R"(}},
  "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}},
  "json": {"type": "ExportJson", "params": {"path": ")" + out + R"(/info.json"}, "inputs": {"table": "info.info"}}
}})";
}

// A graph baking a textured mesh (ReadMesh -> BakeAttributes -> ExportPly).
std::string bakeGraph(const std::string& mesh, const std::string& out, const std::string& bakeParams = "") {
  return R"({"version": 1, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": ")" + mesh + R"("}},
  "bake": {"type": "BakeAttributes", "params": {)" + bakeParams + R"(}, "inputs": {"mesh": "read.mesh"}},
  "ply": {"type": "ExportPly", "params": {"path": ")" + out + R"(/baked.ply"}, "inputs": {"mesh": "bake.mesh"}}
}})";
}

// A graph with one processing node of `type` and `params` on a mesh, its first output exported as JSON
// through MeshInfo.
std::string nodeGraph(const std::string& mesh, const std::string& out, const std::string& type, const std::string& params,
                      const std::string& outPort) {
  return R"({"version": 1, "nodes": {
  "read": {"type": "ReadMesh", "params": {"path": ")" + mesh + R"("}},
  "x": {"type": ")" + type + R"(", "params": {)" + params + R"(}, "inputs": {"mesh": "read.mesh"}},
  "info": {"type": "MeshInfo", "inputs": {"mesh": "read.mesh"}},
  "json": {"type": "ExportJson", "params": {"path": ")" + out + R"(/info.json"}, "inputs": {"table": "info.info"}},
  "sink": {"type": "MergeMeshes", "inputs": {"a": "read.mesh", "b": ")" + outPort + R"("}}
}})";
}

void writePng(const std::string& path, int w, int h) {
  fs::create_directories(fs::path(path).parent_path());
  std::vector<unsigned char> px(size_t(w) * h * 4);
  for (size_t i = 0; i < px.size(); ++i) px[i] = (unsigned char)(37 * i);
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(w, h, 4, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(path, spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
  out->close();
}

uint32_t crc32(const unsigned char* d, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= d[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}

// A syntactically well-formed PNG whose IHDR says 0 x 0 pixels.
std::string zeroSizePng() {
  std::string s = "\x89PNG\r\n\x1a\n";
  auto be32 = [](uint32_t v) { return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)}; };
  std::string ihdr = "IHDR" + be32(0) + be32(0) + std::string{8, 6, 0, 0, 0};
  s += be32(13) + ihdr + be32(crc32((const unsigned char*)ihdr.data(), ihdr.size()));
  std::string iend = "IEND";
  s += be32(0) + iend + be32(crc32((const unsigned char*)iend.data(), 4));
  return s;
}

std::string binaryPly(int nv, int nf) {
  std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(nv) +
                  "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(nf) +
                  "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < nv; ++i) {
    float p[3] = {float(i % 7), float(i % 5), float(i % 3)};
    h.append((const char*)p, sizeof p);
  }
  for (int f = 0; f < nf; ++f) {
    h.push_back(char(3));
    int idx[3] = {f % nv, (f + 1) % nv, (f + 2) % nv};
    h.append((const char*)idx, sizeof idx);
  }
  return h;
}

std::string gltfTriangle(const std::string& bufferUri, bool embed) {
  // One triangle: 3 float3 positions (36 bytes) + 3 ushort indices (6 bytes, padded to 8).
  std::string bin(44, '\0');
  float p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), p, 36);
  uint16_t idx[3] = {0, 1, 2};
  std::memcpy(bin.data() + 36, idx, 6);
  std::string uri = bufferUri;
  if (embed) {
    static const char* b64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string e;
    for (size_t i = 0; i < bin.size(); i += 3) {
      uint32_t v = uint32_t((unsigned char)bin[i]) << 16;
      if (i + 1 < bin.size()) v |= uint32_t((unsigned char)bin[i + 1]) << 8;
      if (i + 2 < bin.size()) v |= uint32_t((unsigned char)bin[i + 2]);
      e += b64[(v >> 18) & 63];
      e += b64[(v >> 12) & 63];
      e += i + 1 < bin.size() ? b64[(v >> 6) & 63] : '=';
      e += i + 2 < bin.size() ? b64[v & 63] : '=';
    }
    uri = "data:application/octet-stream;base64," + e;
  }
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": 44, "uri": ")" + uri + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]})";
}

// A .glb container holding gltfTriangle's JSON and its binary chunk.
std::string glbTriangle() {
  std::string json = gltfTriangle("", false);
  // Replace the buffer (uri-less in GLB).
  auto p = json.find(R"("buffers": [)");
  auto q = json.find(']', p);
  json = json.substr(0, p) + R"("buffers": [{"byteLength": 44}])" + json.substr(q + 1);
  while (json.size() % 4) json += ' ';
  std::string bin(44, '\0');
  float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, 36);
  uint16_t idx[3] = {0, 1, 2};
  std::memcpy(bin.data() + 36, idx, 6);
  auto le32 = [](uint32_t v) { return std::string{char(v), char(v >> 8), char(v >> 16), char(v >> 24)}; };
  std::string body = le32(uint32_t(json.size())) + "JSON" + json + le32(uint32_t(bin.size())) + std::string("BIN\0", 4) + bin;
  return "glTF" + le32(2) + le32(uint32_t(12 + body.size())) + body;
}

const char* kOcioNoSceneLinear = R"(ocio_profile_version: 2.1
name: broken
roles:
  default: raw
  data: raw
file_rules:
  - !<Rule> {name: Default, colorspace: default}
displays:
  sRGB:
    - !<View> {name: Raw, colorspace: raw}
colorspaces:
  - !<ColorSpace>
    name: raw
    isdata: true
)";

// ---- the table ----------------------------------------------------------------------------------

struct Env {
  const TempDir& t;
  std::string dir(const std::string& n) const { return t / n; }
  std::string graph(const std::string& text) const {
    spit(t / "g.json", text);
    return t / "g.json";
  }
  // `run GRAPH -q --cache CACHE`
  std::string run(const std::string& graphText, const std::string& extra = "") const {
    return "run " + graph(graphText) + " -q --cache " + (t / "cache") + " " + extra;
  }
  std::string out() const { return t / "out"; }
  std::string file(const std::string& n, const std::string& bytes) const {
    spit(t / n, bytes);
    return t / n;
  }
};

struct Case {
  std::string name;
  std::function<std::string(const Env&)> setup;  // returns the CLI arguments
  int code;
  std::vector<std::string> expect;  // substrings of the error line (or of stderr when code == 0)
  // A third-party stderr line tolerated for this case only (libpng prints "libpng error: ..." itself for
  // truncated / 0x0 PNGs until BakeAttributes calls io::checkImageFile before OIIO; see the report).
  std::string tolerated = {};
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

std::string fan(int n) {
  // n triangles around vertex 1 on a unit disc: a manifold disc whose centre has valence n.
  std::string s;
  s.reserve(size_t(n) * 40);
  s += "v 0 0 0\n";
  char buf[96];
  for (int i = 0; i < n; ++i) {
    double a = 2 * M_PI * i / n;
    std::snprintf(buf, sizeof buf, "v %.9f %.9f 0\n", std::cos(a), std::sin(a));
    s += buf;
  }
  for (int i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "f 1 %d %d\n", 2 + i, 2 + (i + 1) % n);
    s += buf;
  }
  return s;
}

std::vector<Case> cases() {
  std::vector<Case> c;
  auto G = [](const std::string& nodes) { return std::string(R"({"version": 1, "nodes": )") + nodes + "}"; };
  // ---- graph files ----
  c.push_back({"MalformedJson", [](const Env& e) { return e.run("{\"version\": 1,\n \"nodes\": {\"a\": {\"type\" \"EmptyMesh\"}}}"); }, 2,
               {"g.json", "malformed JSON at ", "g.json:2:"}});
  c.push_back({"TruncatedJson", [](const Env& e) { return e.run("{\"version\": 1, \"nodes\": {\"a\": {\"type\": \"Empt"); }, 2,
               {"g.json", "malformed JSON"}});
  c.push_back({"EmptyGraphFile", [](const Env& e) { return e.run(""); }, 2, {"g.json", "malformed JSON"}});
  c.push_back({"BinaryGarbageGraph", [](const Env& e) { return e.run(std::string("\x00\xff\xfe{\x80\x81", 6)); }, 2, {"g.json", "malformed JSON"}});
  c.push_back({"InvalidUtf8InString", [](const Env& e) { return e.run("{\"version\": 1, \"nodes\": {\"a\xff\": {\"type\": \"EmptyMesh\"}}}"); }, 2,
               {"g.json", "malformed JSON"}});
  c.push_back({"GraphNotAnObject", [](const Env& e) { return e.run("[1, 2, 3]"); }, 2, {"g.json", "must be a JSON object"}});
  c.push_back({"GraphFileMissing", [](const Env& e) { return "run " + e.dir("nope.json") + " -q --cache " + e.dir("cache"); }, 2,
               {"nope.json", "cannot read graph file"}});
  c.push_back({"GraphFileIsDirectory", [](const Env& e) {
                 fs::create_directories(e.dir("adir.json"));
                 return "run " + e.dir("adir.json") + " -q --cache " + e.dir("cache");
               }, 2, {"adir.json", "cannot read graph file"}});
  c.push_back({"VersionMissing", [](const Env& e) { return e.run(R"({"nodes": {}})"); }, 2, {"g.json", "/version", "missing format version"}});
  c.push_back({"VersionUnknown", [](const Env& e) { return e.run(R"({"version": 2, "nodes": {}})"); }, 2,
               {"g.json", "/version", "unsupported format version 2"}});
  c.push_back({"VersionWrongType", [](const Env& e) { return e.run(R"({"version": "1", "nodes": {}})"); }, 2,
               {"g.json", "/version", "unsupported format version \"1\""}});
  c.push_back({"VersionHuge2pow70", [](const Env& e) { return e.run(R"({"version": 1180591620717411303424, "nodes": {}})"); }, 2,
               {"g.json", "/version", "unsupported format version"}});
  c.push_back({"NumberOverflow1e400", [=](const Env& e) { return e.run(G(R"({"v": {"type": "Voxelize", "params": {"voxel_size": 1e400}}})")); }, 2,
               {"g.json:1:", "number"}});
  c.push_back({"IntParam2pow70", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 1, "rays": 1180591620717411303424}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/rays", "out of range"}});
  c.push_back({"DeepNesting100k", [](const Env& e) {
                 return e.run("{\"version\": 1, \"vars\": {\"x\": " + std::string(100000, '[') + std::string(100000, ']') + "}, \"nodes\": {}}");
               }, 2, {"g.json", "nesting"}});
  c.push_back({"DeepNestingUnclosed", [](const Env& e) { return e.run(std::string(100000, '[')); }, 2, {"g.json", "malformed JSON"}});
  c.push_back({"UnknownTopKey", [](const Env& e) { return e.run(R"({"version": 1, "nodez": {}})"); }, 2,
               {"g.json", "/nodez", "did you mean 'nodes'"}});
  c.push_back({"NodesWrongType", [](const Env& e) { return e.run(R"({"version": 1, "nodes": [1]})"); }, 2, {"g.json", "/nodes", "expected an object"}});
  c.push_back({"ParamWrongType", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "c": {"type": "ClassifyMacroSurfaces", "params": {"resolution": "big"}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/c/params/resolution", "expected a float"}});
  c.push_back({"InputRefWrongType", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "c": {"type": "MeshInfo", "inputs": {"mesh": 3}}})"));
               }, 2, {"g.json", "/nodes/c/inputs/mesh", "expected \"node.port\""}});
  c.push_back({"PortTypeMismatch", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "i": {"type": "MeshInfo", "inputs": {"mesh": "m.mesh"}}, "c": {"type": "MeshInfo", "inputs": {"mesh": "i.info"}}})"));
               }, 2, {"g.json", "/nodes/c/inputs/mesh", "type mismatch"}});
  c.push_back({"UnknownNodeType", [=](const Env& e) { return e.run(G(R"({"a": {"type": "ReadMesch"}})")); }, 2,
               {"g.json", "/nodes/a/type", "did you mean 'ReadMesh'"}});
  c.push_back({"UnknownParam", [=](const Env& e) { return e.run(G(R"({"a": {"type": "EmptyMesh", "params": {"x": 1}}})")); }, 2,
               {"g.json", "/nodes/a/params/x", "unknown param"}});
  c.push_back({"Cycle", [=](const Env& e) {
                 return e.run(G(R"({"a": {"type": "MergeMeshes", "inputs": {"a": "b.mesh", "b": "b.mesh"}}, "b": {"type": "MergeMeshes", "inputs": {"a": "a.mesh", "b": "a.mesh"}}})"));
               }, 2, {"g.json", "cycle: "}});
  c.push_back({"SelfCycle", [=](const Env& e) {
                 return e.run(G(R"({"a": {"type": "MergeMeshes", "inputs": {"a": "a.mesh", "b": "a.mesh"}}})"));
               }, 2, {"g.json", "/nodes/a", "cycle: a -> a"}});
  c.push_back({"UndefinedVariable", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "c": {"type": "ClassifyMacroSurfaces", "params": {"resolution": "${nope}"}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/c/params/resolution", "nope"}});
  c.push_back({"RepeatCountHuge", [](const Env& e) {
                 return e.run(R"({"version": 1, "repeat": {"b": {"count": 1e12, "nodes": {"m": {"type": "EmptyMesh"}}}}})");
               }, 2, {"g.json", "/repeat/b/count", "[0, 4096]"}});
  c.push_back({"SetUnknownVariable", [](const Env& e) { return e.run(R"({"version": 1, "vars": {"a": 1}, "nodes": {}})", "--set b=2"); }, 2,
               {"g.json", "/vars", "--set b"}});
  c.push_back({"FileParamMissing", [](const Env& e) { return e.run(readGraph(e.dir("missing.obj"), e.out())); }, 2,
               {"g.json", "/nodes/read/params/path", "file not found", "missing.obj"}});
  c.push_back({"UsageBadThreads", [](const Env& e) { return e.run(R"({"version": 1, "nodes": {}})", "--threads -3"); }, 1, {"--threads"}});
  c.push_back({"UsageBadSet", [](const Env& e) { return e.run(R"({"version": 1, "nodes": {}})", "--set novalue"); }, 1, {"--set", "novalue"}});

  // ---- meshes ----
  c.push_back({"EmptyObj", [](const Env& e) { return e.run(readGraph(e.file("m.obj", ""), e.out())); }, 2,
               {"/nodes/read", "m.obj", "no faces"}});
  c.push_back({"ObjVerticesOnly", [](const Env& e) { return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv 1 0 0\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj", "no faces"}});
  c.push_back({"ObjNanCoordinate", [](const Env& e) { return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:2:", "finite"}});
  c.push_back({"ObjInfCoordinate", [](const Env& e) { return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1e400 0\nf 1 2 3\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:3:", "finite"}});
  c.push_back({"ObjIndexOutOfRange", [](const Env& e) { return e.run(readGraph(e.file("m.obj", std::string(kTri) + "f 1 2 999\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:5:", "999 out of range"}});
  c.push_back({"ObjNegativeIndexBeyondRange", [](const Env& e) { return e.run(readGraph(e.file("m.obj", std::string(kTri) + "f -1 -2 -7\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:5:", "out of range"}});
  c.push_back({"ObjIndexZero", [](const Env& e) { return e.run(readGraph(e.file("m.obj", std::string(kTri) + "f 0 1 2\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:5:"}});
  c.push_back({"ObjIndexHuge", [](const Env& e) { return e.run(readGraph(e.file("m.obj", std::string(kTri) + "f 1 2 99999999999999999999999\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:5:"}});
  c.push_back({"ObjBadNumber", [](const Env& e) { return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n"), e.out())); }, 2,
               {"/nodes/read", "m.obj:2:"}});
  c.push_back({"ObjZeroAreaFacesOnly", [](const Env& e) {
                 return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 1 2\n"), e.out()));
               }, 2, {"/nodes/read", "m.obj", "zero area"}});
  c.push_back({"ObjMissingMtl", [](const Env& e) { return e.run(readGraph(e.file("m.obj", std::string("mtllib gone.mtl\n") + kTri), e.out())); }, 2,
               {"/nodes/read", "m.obj:1:", "gone.mtl", "not found"}});
  c.push_back({"ObjNonManifoldEdgeWorks", [](const Env& e) {
                 // Three triangles on the edge (1,2): the reader splits the third off and says so.
                 return e.run(readGraph(e.file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n"), e.out()));
               }, 0, {"warning: ", "non-manifold"}});
  c.push_back({"ObjMillionFaceFanWorks", [](const Env& e) { return e.run(readGraph(e.file("fan.obj", fan(1000000)), e.out())); }, 0, {}});
  c.push_back({"PlyTruncatedBinary", [](const Env& e) {
                 std::string p = binaryPly(8, 6);
                 return e.run(readGraph(e.file("m.ply", p.substr(0, p.size() - 7)), e.out()));
               }, 2, {"/nodes/read", "m.ply", "unexpected end"}});
  c.push_back({"PlyHeaderOnly", [](const Env& e) {
                 std::string p = binaryPly(8, 6);
                 return e.run(readGraph(e.file("m.ply", p.substr(0, p.find("end_header"))), e.out()));
               }, 2, {"/nodes/read", "m.ply", "end_header"}});
  c.push_back({"PlyHugeCounts", [](const Env& e) {
                 std::string p = binaryPly(8, 6);
                 auto k = p.find("element vertex 8");
                 p.replace(k, 16, "element vertex 4000000000000");
                 return e.run(readGraph(e.file("m.ply", p), e.out()));
               }, 2, {"/nodes/read", "m.ply"}});
  c.push_back({"PlyIndexOutOfRange", [](const Env& e) {
                 std::string p = binaryPly(8, 6);
                 int bad = 1000;
                 std::memcpy(p.data() + p.size() - 4, &bad, 4);
                 return e.run(readGraph(e.file("m.ply", p), e.out()));
               }, 2, {"/nodes/read", "m.ply", "out of range"}});
  c.push_back({"NotAPly", [](const Env& e) { return e.run(readGraph(e.file("m.ply", "hello\n"), e.out())); }, 2, {"/nodes/read", "m.ply", "not a PLY"}});
  c.push_back({"GlbTruncated", [](const Env& e) {
                 std::string g = glbTriangle();
                 return e.run(readGraph(e.file("m.glb", g.substr(0, g.size() - 20)), e.out()));
               }, 2, {"/nodes/read", "m.glb"}});
  c.push_back({"GlbHeaderOnly", [](const Env& e) { return e.run(readGraph(e.file("m.glb", glbTriangle().substr(0, 12)), e.out())); }, 2,
               {"/nodes/read", "m.glb"}});
  c.push_back({"GltfTruncatedJson", [](const Env& e) {
                 std::string g = gltfTriangle("", true);
                 return e.run(readGraph(e.file("m.gltf", g.substr(0, g.size() / 2)), e.out()));
               }, 2, {"/nodes/read", "m.gltf"}});
  c.push_back({"GltfMissingBuffer", [](const Env& e) { return e.run(readGraph(e.file("m.gltf", gltfTriangle("gone.bin", false)), e.out())); }, 2,
               {"/nodes/read", "m.gltf", "gone.bin"}});
  c.push_back({"GltfTruncatedBuffer", [](const Env& e) {
                 e.file("short.bin", std::string(20, '\0'));
                 return e.run(readGraph(e.file("m.gltf", gltfTriangle("short.bin", false)), e.out()));
               }, 2, {"/nodes/read", "m.gltf"}});
  c.push_back({"UnknownMeshExtension", [](const Env& e) { return e.run(readGraph(e.file("m.stl", "solid x\n"), e.out())); }, 2,
               {"/nodes/read", "m.stl", "unknown mesh format"}});

  // ---- textures ----
  auto texCase = [](const std::string& tex, std::function<void(const Env&)> make) {
    return [=](const Env& e) {
      e.file("m.mtl", "newmtl m\nKd 1 1 1\nmap_Kd " + tex + "\n");
      make(e);
      return e.run(bakeGraph(e.file("m.obj", kQuadUv), e.out()));
    };
  };
  c.push_back({"TextureMissing", texCase("gone.png", [](const Env&) {}), 2, {"/nodes/bake", "gone.png"}});
  c.push_back({"TextureTruncated", texCase("t.png", [](const Env& e) {
                 writePng(e.dir("full.png"), 64, 64);
                 std::string b = slurp(e.dir("full.png"));
                 e.file("t.png", b.substr(0, b.size() / 2));
               }), 2, {"/nodes/bake", "t.png"}, "libpng error: "});
  c.push_back({"TextureZeroByZero", texCase("z.png", [](const Env& e) { e.file("z.png", zeroSizePng()); }), 2, {"/nodes/bake", "z.png"},
               "libpng error: "});
  c.push_back({"TextureEmptyFile", texCase("e.png", [](const Env& e) { e.file("e.png", ""); }), 2, {"/nodes/bake", "e.png"}});
  c.push_back({"TextureUnsupportedFormat", texCase("t.xyz", [](const Env& e) { e.file("t.xyz", "not an image\n"); }), 2,
               {"/nodes/bake", "t.xyz"}});
  c.push_back({"TextureIsDirectory", texCase("tdir.png", [](const Env& e) { fs::create_directories(e.dir("tdir.png")); }), 2,
               {"/nodes/bake", "tdir.png"}});

  // ---- OCIO configs ----
  auto ocioCase = [](std::function<std::string(const Env&)> cfg) {
    return [=](const Env& e) {
      e.file("m.mtl", "newmtl m\nKd 0.5 0.5 0.5\n");
      return e.run(bakeGraph(e.file("m.obj", kQuadUv), e.out(), "\"ocio_config\": \"" + cfg(e) + "\""));
    };
  };
  c.push_back({"OcioSyntaxError", ocioCase([](const Env& e) { return e.file("c.ocio", "ocio_profile_version: 2\nroles: [[[\n  :::\n"); }), 2,
               {"/nodes/bake", "c.ocio", "cannot load OCIO config"}});
  c.push_back({"OcioMissingFile", ocioCase([](const Env& e) { return e.dir("gone.ocio"); }), 2,
               {"g.json", "/nodes/bake/params/ocio_config", "file not found"}});
  c.push_back({"OcioNoWorkingSpace", ocioCase([](const Env& e) { return e.file("c.ocio", kOcioNoSceneLinear); }), 2,
               {"/nodes/bake", "c.ocio", "scene_linear"}});
  c.push_back({"OcioEmptyFile", ocioCase([](const Env& e) { return e.file("c.ocio", ""); }), 2, {"/nodes/bake", "c.ocio"}});
  c.push_back({"OcioUnknownColorspaceParam", [](const Env& e) {
                 e.file("m.mtl", "newmtl m\nKd 0.5 0.5 0.5\nmap_Kd ok.png\n");
                 writePng(e.dir("ok.png"), 8, 8);
                 return e.run(bakeGraph(e.file("m.obj", kQuadUv), e.out(), "\"albedo_colorspace\": \"no_such_space\""));
               }, 2, {"/nodes/bake/params/albedo_colorspace", "no_such_space"}});

  // ---- out-of-range params ----
  auto tri = [](const Env& e) { return e.file("m.obj", kTri); };
  c.push_back({"ClassifyResolutionZero", [=](const Env& e) {
                 return e.run(nodeGraph(tri(e), e.out(), "ClassifyMacroSurfaces", R"("resolution": 0)", "x.mesh"));
               }, 2, {"g.json", "/nodes/x/params/resolution", "out of range"}});
  c.push_back({"ClassifyResolutionNegative", [=](const Env& e) {
                 return e.run(nodeGraph(tri(e), e.out(), "ClassifyMacroSurfaces", R"("resolution": -1)", "x.mesh"));
               }, 2, {"g.json", "/nodes/x/params/resolution"}});
  c.push_back({"ClassifyResolution1e30Works", [=](const Env& e) {
                 return e.run(nodeGraph(tri(e), e.out(), "ClassifyMacroSurfaces", R"("resolution": 1e30)", "x.mesh"));
               }, 0, {}});
  c.push_back({"SimplifyResolutionZero", [=](const Env& e) {
                 return e.run(nodeGraph(tri(e), e.out(), "Simplify", R"("resolution": 0)", "x.mesh"));
               }, 2, {"g.json", "/nodes/x/params/resolution"}});
  c.push_back({"VoxelizeRaysZero", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 0.1, "rays": 0}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/rays", "out of range"}});
  c.push_back({"VoxelizeRaysFractional", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 0.1, "rays": 2.5}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/rays", "expected an int"}});
  c.push_back({"VoxelizeSizeZero", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 0}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/voxel_size"}});
  c.push_back({"VoxelizeSize1e31", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 1e31}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/voxel_size", "out of range"}});
  c.push_back({"VoxelizeTooManyVoxels", [=](const Env& e) {
                 // A 1000-unit triangle at r = 1e-3: ~10^12 candidate voxels. Refused before anything is allocated.
                 return e.run(R"({"version": 1, "nodes": {
                   "read": {"type": "ReadMesh", "params": {"path": ")" + e.file("big.obj", "v 0 0 0\nv 1000 0 0\nv 0 1000 0\nf 1 2 3\n") + R"("}},
                   "v": {"type": "Voxelize", "params": {"voxel_size": 1e-3}, "inputs": {"mesh": "read.mesh"}}}})");
               }, 2, {"/nodes/v/params/voxel_size", "candidate voxels", "max_voxels"}});
  c.push_back({"VoxelizeBelowOpenVdbMinimum", [=](const Env& e) {
                 return e.run(R"({"version": 1, "nodes": {
                   "read": {"type": "ReadMesh", "params": {"path": ")" + tri(e) + R"("}},
                   "v": {"type": "Voxelize", "params": {"voxel_size": 1e-6}, "inputs": {"mesh": "read.mesh"}}}})");
               }, 2, {"/nodes/v/params/voxel_size", "OpenVDB"}});
  c.push_back({"VoxelizeOriginNonFinite", [=](const Env& e) {
                 return e.run(G(R"({"m": {"type": "EmptyMesh"}, "v": {"type": "Voxelize", "params": {"voxel_size": 1, "origin": [0, 1e308, "x"]}, "inputs": {"mesh": "m.mesh"}}})"));
               }, 2, {"g.json", "/nodes/v/params/origin"}});
  c.push_back({"LodInputMissing", [](const Env& e) { return "lod " + e.dir("gone.obj") + " -q -o " + e.out() + " --cache " + e.dir("cache"); }, 2,
               {"gone.obj"}});
  c.push_back({"LodLevelsZero", [](const Env& e) { return "lod " + e.file("m.obj", kTri) + " -q -o " + e.out() + " --levels 0"; }, 1, {"--levels"}});
  return c;
}

// Checks a cache directory: no temp files, every entry decodes, every record parses.
void expectCacheClean(const std::string& dir) {
  if (!fs::exists(dir)) return;
  for (auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::string name = e.path().filename().string();
    EXPECT_NE(name.rfind(".tmp", 0), 0u) << "temp file left in the cache: " << e.path();
    if (e.path().extension() == ".lgc") {
      EXPECT_NO_THROW(lodgraph::Cache::decodeEntry(slurp(e.path().string()))) << "corrupt cache entry " << e.path();
    } else if (e.path().extension() == ".lgi") {
      EXPECT_NO_THROW(lodgraph::Cache::decodePayload(slurp(e.path().string()), nullptr)) << "corrupt cache item " << e.path();
    } else if (e.path().extension() == ".json") {
      EXPECT_NO_THROW({ auto j = nlohmann::json::parse(slurp(e.path().string())); (void)j; }) << "corrupt record " << e.path();
    }
  }
}

class BadInput : public ::testing::TestWithParam<Case> {};

TEST_P(BadInput, OneLocatedErrorDocumentedExitCodeNothingHalfWritten) {
  const Case& k = GetParam();
  TempDir t;
  Env env{t};
  std::string args = k.setup(env);
  Result r = runCli(args, t.str());
  SCOPED_TRACE("lodgraph " + args);
  ASSERT_EQ(r.code, k.code) << "stderr:\n" << r.err;
  EXPECT_LT(r.seconds, 60.0) << "took too long";  // generous hang guard, not a speed assertion
  std::vector<std::string> errorLines;
  for (auto& l : lines(r.err)) {
    if (l.rfind("error: ", 0) == 0) errorLines.push_back(l);
    else if (k.code != 0 && l.rfind("warning: ", 0) != 0 && (k.tolerated.empty() || l.rfind(k.tolerated, 0) != 0))
      ADD_FAILURE() << "unexpected stderr line: " << l;  // with -q only errors and warnings go to stderr
  }
  if (k.code == 0) {
    EXPECT_TRUE(errorLines.empty()) << r.err;
    for (auto& s : k.expect) EXPECT_NE(r.err.find(s), std::string::npos) << "expected '" << s << "' in:\n" << r.err;
    EXPECT_TRUE(fs::exists(env.out() + "/info.json")) << r.err;
  } else {
    ASSERT_EQ(errorLines.size(), 1u) << "expected exactly one error line:\n" << r.err;
    const std::string& line = errorLines[0];
    for (auto& s : k.expect) EXPECT_NE(line.find(s), std::string::npos) << "expected '" << s << "' in: " << line;
    EXPECT_LT(line.size(), 600u) << line;
    // Nothing half-written: no output files at all (outputs are written only after a whole run succeeded).
    if (fs::exists(env.out()))
      for (auto& f : fs::recursive_directory_iterator(env.out())) ADD_FAILURE() << "output left behind: " << f.path();
  }
  expectCacheClean(t / "cache");
}

INSTANTIATE_TEST_SUITE_P(Cases, BadInput, ::testing::ValuesIn(cases()),
                         [](const ::testing::TestParamInfo<Case>& i) { return i.param.name; });

TEST(BadInputTable, HasAtLeastFortyCases) { EXPECT_GE(cases().size(), 40u); }

// The texture pre-check refuses what libpng would complain about on stderr, naming the file.
TEST(BadInputTextures, PngPreCheckNamesTheFile) {
  TempDir t;
  writePng(t / "ok.png", 16, 16);
  EXPECT_NO_THROW(lodgraph::io::checkImageFile(t / "ok.png"));
  std::string b = slurp(t / "ok.png");
  auto refused = [&](const std::string& name, const std::string& bytes, const std::string& phrase) {
    spit(t / name, bytes);
    try {
      lodgraph::io::checkImageFile(t / name);
      ADD_FAILURE() << name << " accepted";
    } catch (const lodgraph::InputError& e) {
      EXPECT_EQ(e.where(), t / name);
      EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
    }
  };
  for (size_t cut : {size_t(9), size_t(20), b.size() / 2, b.size() - 1}) refused("cut.png", b.substr(0, cut), "truncated PNG");
  refused("zero.png", zeroSizePng(), "0 x 0 pixels");
  refused("empty.png", "", "empty");
  EXPECT_THROW(lodgraph::io::checkImageFile(t / "gone.png"), lodgraph::InputError);
  spit(t / "other.tga", "not checked beyond existence");
  EXPECT_NO_THROW(lodgraph::io::checkImageFile(t / "other.tga"));
}

// `lodgraph lod --resolution 1e-6` on the built-in tree (a few metres tall) must fail fast with a clear
// message instead of trying to build ~10^13 voxels per level. Time bound: a hang guard only.
TEST(BadInputLimits, LodTinyResolutionFailsFast) {
  TempDir t;
  Result r = runCli("lod -q -o " + (t / "out") + " --cache " + (t / "cache") + " --levels 2 --resolution 1e-6", t.str());
  EXPECT_NE(r.code, 0) << r.err;
  EXPECT_LT(r.seconds, 30.0) << r.err;
  std::vector<std::string> errorLines;
  for (auto& l : lines(r.err))
    if (l.rfind("error: ", 0) == 0) errorLines.push_back(l);
  ASSERT_EQ(errorLines.size(), 1u) << r.err;
  EXPECT_NE(errorLines[0].find("resolution"), std::string::npos) << errorLines[0];
  // No LoD file of the chain was written (the generated input asset may be).
  for (const char* f : {"lod0.ply", "lod0.vdb", "manifest.json"}) EXPECT_FALSE(fs::exists(t / ("out/" + std::string(f))));
  expectCacheClean(t / "cache");
}

}  // namespace
