// Content hashing for cache keys: XXH3-128 (libxxhash), never std::hash.
#pragma once
#include <cstdint>
#include <string>
#include <string_view>
#include <memory>

namespace lodgraph {

struct Hash128 {
  uint64_t lo = 0, hi = 0;
  bool operator==(const Hash128&) const = default;
  std::string hex() const;  // 32 lowercase hex digits
  static Hash128 fromHex(std::string_view s);  // throws std::invalid_argument
};

// Streaming XXH3-128 hasher. Each add() of a variable-length item is length-prefixed, so
// ("ab","c") and ("a","bc") hash differently.
class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;
  Hasher& add(std::string_view bytes);
  Hasher& addRaw(const void* data, size_t n);
  Hasher& add(uint64_t v);
  Hasher& add(int64_t v) { return add(static_cast<uint64_t>(v)); }
  Hasher& add(double v);
  Hasher& add(const Hash128& h);
  Hash128 digest() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

Hash128 hashBytes(std::string_view bytes);
// Hash of a file's contents (streamed). Throws InputError naming the file if it cannot be read.
Hash128 hashFile(const std::string& path);
uint64_t hash64(std::string_view bytes);

}  // namespace lodgraph
