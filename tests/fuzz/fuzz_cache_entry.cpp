// libFuzzer target: the on-disk cache entry reader (graph/src/cache.cpp: magic, format, type name,
// size, XXH3 checksum) and the deserializer of every registered port value type (Mesh, Volume,
// FaceData, Table, FileSet, Image, CollapseRecord, VoxelHits, RenderImages, ...).
//
// A random mutation almost never passes the checksum, so each input is used three ways:
//   1. as a whole entry: Cache::decodeEntry(bytes);
//   2. byte 0 picks a registered value type, the rest is its payload, deserialized directly;
//   3. the same payload wrapped in a valid entry (Cache::encodeEntry) and decoded.
// Deserializers must succeed or throw (std::runtime_error is their documented failure). On success
// the value must re-serialize to bytes that deserialize again and re-serialize identically (a
// fixed point: the cache's content hashes depend on it), and memoryBytes must not crash.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include <filesystem>
#include <fstream>

#include <openvdb/openvdb.h>

#include "fuzz_common.hpp"
#include "lodgraph/cache.hpp"
#include "lodgraph/data/facedata.hpp"
#include "lodgraph/data/files.hpp"
#include "lodgraph/data/image.hpp"
#include "lodgraph/data/mesh.hpp"
#include "lodgraph/data/table.hpp"
#include "lodgraph/data/volume.hpp"
#include "lodgraph/value.hpp"
#include "render/render_core.hpp"
#include "simplify/edge_collapse.hpp"
#include "voxel/voxel_hits.hpp"

using namespace lodgraph;

namespace {
std::vector<const ValueType*> gTypes;

void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_cache_entry: invariant violated: %s\n", what);
    std::abort();
  }
}

std::string serialize(const Value& v) {
  ByteWriter w;
  v.type->serialize(v.data.get(), w);
  return w.take();
}

void checkValue(const Value& v) {
  check(bool(v), "decoded value is non-null");
  if (v.type->memoryBytes) (void)v.type->memoryBytes(v.data.get());
  std::string once = serialize(v);
  ByteReader r(once);
  Value again{v.type, v.type->deserialize(r)};
  check(r.atEnd(), "re-serialized payload is consumed exactly");
  check(serialize(again) == once, "serialize(deserialize(serialize(v))) is a fixed point");
}
}  // namespace

// Seed corpus: one small valid entry per value type, written when LODGRAPH_FUZZ_WRITE_SEEDS=DIR
// (tests/fuzz/README.md). Each file is "<type index byte> + payload" (path 2 of the target).
namespace {
std::shared_ptr<Mesh> seedMesh() {
  auto m = std::make_shared<Mesh>();
  TriMesh::VertexHandle v[4];
  for (int i = 0; i < 4; ++i) v[i] = m->editOm().add_vertex({double(i & 1), double(i >> 1), 0.25 * i});
  for (auto f : {m->addTriangle(v[0], v[1], v[2]), m->addTriangle(v[1], v[3], v[2])}) {
    m->setDefaultAttributes(f);
    for (auto h : m->om().fh_range(f)) m->editOm().set_texcoord2D(h, {0.5f, 0.25f});
  }
  m->materials.emplace_back();
  m->sourceName = "seed.obj";
  return m;
}

template <class T>
Value valueOf(std::shared_ptr<const T> p) {
  return Value{ValueTypeRegistry::instance().find(typeid(T)), p};
}

void writeSeeds(const std::string& dir) {
  std::vector<Value> vals;
  vals.push_back(valueOf<Mesh>(seedMesh()));
  auto table = std::make_shared<Table>();
  table->data = {{"faces", 2}, {"name", "seed"}, {"list", {1.5, -2, nullptr, true}}};
  vals.push_back(valueOf<Table>(table));
  auto fd = std::make_shared<FaceData>();
  fd->name = "coverage";
  fd->components = 2;
  fd->values = {0.f, 1.f, 0.5f, 0.25f};
  vals.push_back(valueOf<FaceData>(fd));
  auto img = std::make_shared<Image>();
  img->width = 2, img->height = 1, img->channels = 2;
  img->channelNames = {"R", "A"};
  img->pixels = {0.f, 1.f, 0.5f, 1.f};
  img->colorSpace = "lin_rec709";
  vals.push_back(valueOf<Image>(img));
  auto files = std::make_shared<FileSet>();
  files->files.push_back({"out/a.txt", "hello"});
  vals.push_back(valueOf<FileSet>(files));
  auto vol = std::make_shared<Volume>();
  auto grid = openvdb::FloatGrid::create(0.f);
  grid->setName("density");
  grid->tree().setValue(openvdb::Coord(1, 2, 3), 0.5f);
  vol->grids.push_back(grid);
  vol->metadata = {{"lod", 1}};
  vals.push_back(valueOf<Volume>(vol));
  auto rec = std::make_shared<CollapseRecord>();
  rec->inVertices = 4, rec->inFaces = 2, rec->resolution = 0.5;
  rec->vertexMap = {0, 1, 2, 3};
  rec->faceMap = {0, 1};
  rec->outFaceSource = {0, 1};
  rec->geometry = seedMesh();
  vals.push_back(valueOf<CollapseRecord>(rec));
  auto hits = std::make_shared<VoxelHits>();
  hits->voxelSize = 0.5, hits->raysPerVoxel = 4, hits->sampling = "stratified", hits->faceCount = 2, hits->raysCast = 8;
  hits->coords = {{0, 0, 0}, {1, 0, 0}};
  hits->rays = {4, 4};
  hits->hits = {2, 0};
  hits->begin = {0, 1, 1};
  hits->faces = {1};
  hits->counts = {2};
  vals.push_back(valueOf<VoxelHits>(hits));
  auto ri = std::make_shared<render::RenderImages>();
  ri->cameras.resize(1);
  ri->coverage.push_back(*img);
  ri->shaded.push_back(*img);
  ri->colorSpace = "lin_rec709";
  vals.push_back(valueOf<render::RenderImages>(ri));
  for (const Value& v : vals) {
    if (!v.type) std::abort();
    size_t idx = 0;
    while (gTypes[idx] != v.type) ++idx;
    ByteWriter w;
    v.type->serialize(v.data.get(), w);
    std::ofstream(dir + "/" + v.type->name + ".bin", std::ios::binary) << char(idx) << w.bytes();
    std::ofstream(dir + "/" + v.type->name + ".lgc", std::ios::binary) << Cache::encodeEntry(v);
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // The core types register with the registry; the node library's value types (this target
  // compiles their sources, not the whole node library) are registered explicitly.
  registerCollapseRecordType();
  registerVoxelHitsType();
  render::registerRenderImagesType();
  openvdb::initialize();
  gTypes = ValueTypeRegistry::instance().all();
  if (gTypes.empty()) std::abort();
  if (const char* dir = std::getenv("LODGRAPH_FUZZ_WRITE_SEEDS")) {
    writeSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string_view bytes(reinterpret_cast<const char*>(data), size);
  fuzz::expectCleanFailure([&] { checkValue(Cache::decodeEntry(bytes)); }, true);
  if (size == 0) return 0;
  const ValueType* t = gTypes[data[0] % gTypes.size()];
  // Volume payloads are OpenVDB streams, and libopenvdb's reader is not hardened against corrupt
  // data (fuzzing: Debian's libopenvdb aborts on an assertion in DelayedLoadMetadata::getMask).
  // On disk they are only reached after the XXH3 checksum (path 1, still fuzzed above), so an
  // entry damaged on disk is rejected; the unchecked paths 2 and 3 skip them.
  if (t->name == "Volume") return 0;
  std::string_view payload = bytes.substr(1);
  fuzz::expectCleanFailure(
      [&] {
        ByteReader r(payload);
        Value v{t, t->deserialize(r)};
        r.expectEnd();
        checkValue(v);
      },
      true);
  fuzz::expectCleanFailure([&] { checkValue(Cache::decodeEntry(Cache::encodeEntry(t->name, payload))); }, true);
  return 0;
}
