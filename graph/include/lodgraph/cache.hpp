// The content-addressed cache: a size-bounded in-memory LRU over an on-disk store.
//
// On disk (DIR/objects/ab/<key>.lgc) an entry is: magic "LGC1", format version, value type name,
// payload size, XXH3-64 of the payload, payload. Entries are written to a unique temp file and
// renamed into place (atomic on POSIX), so concurrent runs sharing DIR never see a partial entry;
// a truncated or corrupt entry is reported as a warning, ignored and overwritten.
// DIR/records/<id>.json keeps the last key components per (graph file, node id), to say *why* a
// node recomputed (which param, input or file changed).
#pragma once
#include <list>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

#include "lodgraph/hash.hpp"
#include "lodgraph/node.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

class Cache {
 public:
  // dir empty: memory only. memoryBudget: bytes of values kept resident.
  explicit Cache(std::string dir, size_t memoryBudget = size_t(2) << 30);
  const std::string& dir() const { return dir_; }
  bool persistent() const { return !dir_.empty(); }

  // True if an entry exists (memory, or on disk with a valid header). Does not read the payload.
  bool contains(const Hash128& key) const;
  // Loads a value. On a corrupt entry returns nullopt and sets *warning (the entry is removed).
  std::optional<Value> get(const Hash128& key, std::string* warning = nullptr);
  // Stores a value (memory, and disk when persistent). Throws OutputError on a write failure.
  void put(const Hash128& key, const Value& v);
  // Same, with the value's serialized payload already at hand (avoids serializing twice).
  void putSerialized(const Hash128& key, const Value& v, std::string_view payload);

  // Per-item entries (ComputeContext::cachedItem): raw bytes under DIR/items/ab/<key>.lgi, same
  // checksummed format. getItem returns nullopt when absent (always, for a memory-only cache:
  // items only pay off across runs); a corrupt entry is removed and *warning set.
  std::optional<std::string> getItem(const Hash128& key, std::string* warning = nullptr);
  void putItem(const Hash128& key, std::string_view bytes);  // throws OutputError on a write failure
  std::string itemPath(const Hash128& key) const;

  std::optional<Json> getRecord(const std::string& ident) const;
  void putRecord(const std::string& ident, const Json& rec);

  std::string entryPath(const Hash128& key) const;
  size_t residentBytes() const;
  // Test hook: fail every disk write (simulates a full disk).
  void setFailWrites(bool f) { failWrites_ = f; }

  // Encodes/decodes one entry (exposed for the fuzzer and tests). decode throws on corruption.
  static std::string encodeEntry(const Value& v);
  static std::string encodeEntry(const std::string& typeName, std::string_view payload);
  static Value decodeEntry(std::string_view bytes);
  // Validates an entry's header and checksum; returns its payload and sets *typeName. Throws.
  static std::string_view decodePayload(std::string_view bytes, std::string* typeName);

 private:
  void remember(const Hash128& key, const Value& v);
  std::string dir_;
  size_t budget_;
  bool failWrites_ = false;
  mutable std::mutex m_;
  struct Slot {
    Value v;
    size_t bytes;
    std::list<std::string>::iterator lru;
  };
  std::unordered_map<std::string, Slot> mem_;
  std::list<std::string> lru_;  // front = most recent
  size_t resident_ = 0;
};

std::string defaultCacheDir();

}  // namespace lodgraph
