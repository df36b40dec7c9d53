// Content-addressed cache: in-memory LRU over an on-disk store with atomic, checksummed entries.
#include "lodgraph/cache.hpp"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "lodgraph/error.hpp"

namespace lodgraph {

namespace fs = std::filesystem;

namespace {
constexpr char kMagic[4] = {'L', 'G', 'C', '1'};
constexpr uint32_t kEntryFormat = 1;

// Temp files are named ".tmp.<file>.<host>.<pid>.<counter>.<random>" so that leftovers of a killed
// run (kill -9, power loss) can be told apart from the temp files of live concurrent writers.
const std::string& hostTag() {
  static const std::string tag = [] {
    char h[256] = {0};
    ::gethostname(h, sizeof h - 1);
    return hashBytes(std::string(h)).hex().substr(0, 8);
  }();
  return tag;
}

std::string uniqueSuffix() {
  static std::atomic<uint64_t> counter{0};
  thread_local std::mt19937_64 rng(std::random_device{}() ^ (uint64_t(::getpid()) << 32));
  return hostTag() + "." + std::to_string(::getpid()) + "." + std::to_string(counter++) + "." + std::to_string(rng());
}

// Fault injection for tests (README "Caching"): LODGRAPH_FAULT_CACHE_WRITE=N makes the Nth disk write
// of this process (1-based, entries and records alike) and every later one fail with ENOSPC after
// half of the bytes reached the temp file, exactly like a full disk.
bool injectedFault() {
  static const long n = [] {
    const char* e = std::getenv("LODGRAPH_FAULT_CACHE_WRITE");
    return e && *e ? std::strtol(e, nullptr, 10) : 0L;
  }();
  static std::atomic<long> writes{0};
  return n > 0 && ++writes >= n;
}

// Removes the temp files a dead process of this host left in `dir` (not recursive).
void sweepDeadTemps(const fs::path& dir) {
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::string name = it->path().filename().string();
    if (name.rfind(".tmp.", 0) != 0) continue;
    std::vector<std::string> tok;
    for (size_t a = 0, b; a <= name.size(); a = b + 1) {
      b = name.find('.', a);
      if (b == std::string::npos) b = name.size();
      tok.push_back(name.substr(a, b - a));
    }
    if (tok.size() < 6 || tok[tok.size() - 4] != hostTag()) continue;
    char* endp = nullptr;
    long pid = std::strtol(tok[tok.size() - 3].c_str(), &endp, 10);
    if (pid <= 0 || *endp) continue;
    if (::kill(pid_t(pid), 0) == -1 && errno == ESRCH) {
      std::error_code rc;
      fs::remove(it->path(), rc);
    }
  }
}

// Write head + body to `path` via a unique temp file + rename (POSIX calls, so errors carry errno). Throws
// OutputError naming the entry path; the temp file is removed on every failure. Two parts so that an entry's
// header and its (tens of MB) payload are written as they are, without first being copied into one buffer.
void atomicWrite(const fs::path& path, std::string_view head, std::string_view body, bool fail) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) throw OutputError("cannot create cache directory: " + ec.message(), path.parent_path().string());
  fs::path tmp = path.parent_path() / (".tmp." + path.filename().string() + "." + uniqueSuffix());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError(std::string("cannot write cache entry: ") + std::strerror(errno), path.string());
  auto failWith = [&](int err, const std::string& suffix) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw OutputError(std::string("cannot write cache entry: ") + std::strerror(err) + suffix, path.string());
  };
  const bool inject = injectedFault();
  const size_t total = head.size() + body.size();
  size_t limit = inject ? total / 2 : total;  // the injected fault: a torn write of half the entry
  if (fail) limit = 0;
  for (std::string_view part : {head, body}) {
    const size_t n = std::min(part.size(), limit);
    limit -= n;
    size_t done = 0;
    while (done < n) {
      ssize_t w = ::write(fd, part.data() + done, n - done);
      if (w < 0) {
        if (errno == EINTR) continue;
        failWith(errno, "");
      }
      done += size_t(w);
    }
  }
  if (inject) failWith(ENOSPC, " (injected by LODGRAPH_FAULT_CACHE_WRITE)");
  if (fail) failWith(ENOSPC, " (test hook setFailWrites)");
  if (::close(fd) != 0) {
    int err = errno;
    ::unlink(tmp.c_str());
    throw OutputError(std::string("cannot write cache entry: ") + std::strerror(err), path.string());
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw OutputError("cannot rename cache entry into place: " + ec.message(), path.string());
  }
}
void atomicWrite(const fs::path& path, std::string_view bytes, bool fail) { atomicWrite(path, bytes, {}, fail); }
}  // namespace

namespace {
// Reads a whole file with one sized read (entries are tens of MB: no per-character stream copy).
bool readWholeFile(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return false;
  std::streamoff n = in.tellg();
  if (n < 0) return false;
  out.resize(size_t(n));
  in.seekg(0);
  if (n > 0 && !in.read(out.data(), n)) out.resize(size_t(std::max<std::streamsize>(0, in.gcount())));
  return true;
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
    // Temp files of killed runs (never valid entries: entries only appear by rename) are removed.
    sweepDeadTemps(fs::path(dir_) / "records");
    for (const char* sub : {"objects", "items"})
      for (fs::directory_iterator it(fs::path(dir_) / sub, ec), end; !ec && it != end; it.increment(ec))
        if (it->is_directory()) sweepDeadTemps(it->path());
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

namespace {
// An entry is this header followed by the payload itself.
std::string entryHeader(const std::string& typeName, std::string_view payload) {
  ByteWriter w;
  w.raw(kMagic, 4);
  w.u32(kEntryFormat);
  w.str(typeName);
  w.u64(payload.size());
  w.u64(hash64(payload));
  return w.take();
}
}  // namespace

std::string Cache::encodeEntry(const std::string& typeName, std::string_view payload) {
  std::string e = entryHeader(typeName, payload);
  e.append(payload.data(), payload.size());
  return e;
}

std::string_view Cache::decodePayload(std::string_view bytes, std::string* typeName) {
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
  if (typeName) *typeName = std::move(type);
  return payload;
}

Value Cache::decodeEntry(std::string_view bytes) {
  std::string type;
  std::string_view payload = decodePayload(bytes, &type);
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
  std::string bytes;
  if (!readWholeFile(path, bytes)) return std::nullopt;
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
  atomicWrite(entryPath(key), entryHeader(v.type->name, payload), payload, failWrites_);  // = encodeEntry
}

std::string Cache::itemPath(const Hash128& key) const {
  std::string h = key.hex();
  return (fs::path(dir_) / "items" / h.substr(0, 2) / (h + ".lgi")).string();
}

std::optional<std::string> Cache::getItem(const Hash128& key, std::string* warning) {
  if (dir_.empty()) return std::nullopt;
  std::string path = itemPath(key);
  std::string bytes;
  if (!readWholeFile(path, bytes)) return std::nullopt;
  try {
    std::string type;
    std::string_view payload = decodePayload(bytes, &type);
    if (type != "item") throw std::runtime_error("not an item entry");
    return std::string(payload);
  } catch (const std::exception& e) {
    if (warning) *warning = "corrupt cache item " + path + " (" + e.what() + "): ignored, recomputing";
    std::error_code ec;
    fs::remove(path, ec);
    return std::nullopt;
  }
}

void Cache::putItem(const Hash128& key, std::string_view bytes) {
  if (dir_.empty()) return;
  atomicWrite(itemPath(key), entryHeader("item", bytes), bytes, failWrites_);  // = encodeEntry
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
