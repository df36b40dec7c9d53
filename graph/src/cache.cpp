// Content-addressed cache: in-memory LRU over an on-disk store with atomic, checksummed entries.
#include "lodgraph/cache.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <unistd.h>

#include "lodgraph/error.hpp"

namespace lodgraph {

namespace fs = std::filesystem;

namespace {
constexpr char kMagic[4] = {'L', 'G', 'C', '1'};
constexpr uint32_t kEntryFormat = 1;

std::string uniqueSuffix() {
  static std::atomic<uint64_t> counter{0};
  thread_local std::mt19937_64 rng(std::random_device{}() ^ (uint64_t(::getpid()) << 32));
  return std::to_string(::getpid()) + "." + std::to_string(counter++) + "." + std::to_string(rng());
}

// Write bytes to `path` via a unique temp file + rename. Throws OutputError.
void atomicWrite(const fs::path& path, std::string_view bytes, bool fail) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  fs::path tmp = path.parent_path() / (".tmp." + path.filename().string() + "." + uniqueSuffix());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw OutputError("cannot write cache entry (directory not writable?)", tmp.string());
    if (fail) out.setstate(std::ios::badbit);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      fs::remove(tmp, ec);
      throw OutputError("cannot write cache entry (disk full?)", path.string());
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw OutputError("cannot rename cache entry into place: " + ec.message(), path.string());
  }
}
}  // namespace

std::string defaultCacheDir() {
  if (const char* e = std::getenv("LODGRAPH_CACHE")) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/lodgraph";
  if (const char* h = std::getenv("HOME"); h && *h) return std::string(h) + "/.cache/lodgraph";
  return (fs::temp_directory_path() / "lodgraph-cache").string();
}

Cache::Cache(std::string dir, size_t memoryBudget) : dir_(std::move(dir)), budget_(memoryBudget) {
  if (!dir_.empty()) {
    std::error_code ec;
    fs::create_directories(fs::path(dir_) / "objects", ec);
    if (ec) throw OutputError("cannot create cache directory: " + ec.message(), dir_);
    fs::create_directories(fs::path(dir_) / "records", ec);
  }
}

std::string Cache::entryPath(const Hash128& key) const {
  std::string h = key.hex();
  return (fs::path(dir_) / "objects" / h.substr(0, 2) / (h + ".lgc")).string();
}

std::string Cache::encodeEntry(const Value& v) {
  ByteWriter payload;
  v.type->serialize(v.data.get(), payload);
  return encodeEntry(v.type->name, payload.bytes());
}

std::string Cache::encodeEntry(const std::string& typeName, std::string_view payload) {
  ByteWriter w;
  w.raw(kMagic, 4);
  w.u32(kEntryFormat);
  w.str(typeName);
  w.u64(payload.size());
  w.u64(hash64(payload));
  w.raw(payload.data(), payload.size());
  return w.take();
}

Value Cache::decodeEntry(std::string_view bytes) {
  ByteReader r(bytes);
  auto magic = r.rawView(4);
  if (magic != std::string_view(kMagic, 4)) throw std::runtime_error("not a lodgraph cache entry");
  if (r.u32() != kEntryFormat) throw std::runtime_error("unsupported cache entry format");
  std::string type = r.str();
  uint64_t size = r.u64();
  uint64_t sum = r.u64();
  if (size != r.remaining()) throw std::runtime_error("truncated cache entry");
  auto payload = r.rawView(size);
  if (hash64(payload) != sum) throw std::runtime_error("cache entry checksum mismatch");
  const ValueType* t = ValueTypeRegistry::instance().find(type);
  if (!t) throw std::runtime_error("cache entry of unknown value type '" + type + "'");
  ByteReader pr(payload);
  Value v{t, t->deserialize(pr)};
  pr.expectEnd();
  return v;
}

bool Cache::contains(const Hash128& key) const {
  {
    std::lock_guard<std::mutex> lock(m_);
    if (mem_.count(key.hex())) return true;
  }
  if (dir_.empty()) return false;
  std::error_code ec;
  return fs::is_regular_file(entryPath(key), ec);
}

void Cache::remember(const Hash128& key, const Value& v) {
  size_t bytes = v.type->memoryBytes ? v.type->memoryBytes(v.data.get()) : 0;
  std::lock_guard<std::mutex> lock(m_);
  std::string k = key.hex();
  auto it = mem_.find(k);
  if (it != mem_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second.lru);
    return;
  }
  if (bytes > budget_) return;  // too large to keep resident; the disk store still has it
  lru_.push_front(k);
  mem_[k] = Slot{v, bytes, lru_.begin()};
  resident_ += bytes;
  while (resident_ > budget_ && !lru_.empty()) {
    auto victim = mem_.find(lru_.back());
    resident_ -= victim->second.bytes;
    mem_.erase(victim);
    lru_.pop_back();
  }
}

std::optional<Value> Cache::get(const Hash128& key, std::string* warning) {
  {
    std::lock_guard<std::mutex> lock(m_);
    auto it = mem_.find(key.hex());
    if (it != mem_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.lru);
      return it->second.v;
    }
  }
  if (dir_.empty()) return std::nullopt;
  std::string path = entryPath(key);
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  try {
    Value v = decodeEntry(bytes);
    remember(key, v);
    return v;
  } catch (const std::exception& e) {
    if (warning) *warning = "corrupt cache entry " + path + " (" + e.what() + "): ignored, recomputing";
    std::error_code ec;
    fs::remove(path, ec);
    return std::nullopt;
  }
}

void Cache::put(const Hash128& key, const Value& v) {
  remember(key, v);
  if (dir_.empty()) return;
  atomicWrite(entryPath(key), encodeEntry(v), failWrites_);
}

void Cache::putSerialized(const Hash128& key, const Value& v, std::string_view payload) {
  remember(key, v);
  if (dir_.empty()) return;
  atomicWrite(entryPath(key), encodeEntry(v.type->name, payload), failWrites_);
}

std::optional<Json> Cache::getRecord(const std::string& ident) const {
  if (dir_.empty()) return std::nullopt;
  std::ifstream in(fs::path(dir_) / "records" / (ident + ".json"));
  if (!in) return std::nullopt;
  try {
    Json j = Json::parse(in);
    if (!j.is_object()) return std::nullopt;
    return j;
  } catch (...) {
    return std::nullopt;  // a torn or foreign record only loses the "why" explanation
  }
}

void Cache::putRecord(const std::string& ident, const Json& rec) {
  if (dir_.empty()) return;
  atomicWrite(fs::path(dir_) / "records" / (ident + ".json"), rec.dump(), failWrites_);
}

size_t Cache::residentBytes() const {
  std::lock_guard<std::mutex> lock(m_);
  return resident_;
}

}  // namespace lodgraph
