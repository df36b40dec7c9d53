#include "lodgraph/hash.hpp"

#include <cstdio>
#include <stdexcept>

#define XXH_INLINE_ALL
#include <xxhash.h>

// libxxhash's run-time dispatched update (AVX-512 / AVX2 / SSE2, picked from the CPU once): the inlined code is
// compiled for the baseline x86-64 (SSE2) and hashed ~64 us per MiB here against ~16 us dispatched (a mesh's
// topology hash walks its positions, corners and UVs). XXH3 is defined independently of the vector width: the
// digests are the same bytes either way. The state is the header's XXH3_state_t (same package as the library).
// Declared here: xxh_x86dispatch.h's prototypes become static inline under XXH_INLINE_ALL (XXH_PUBLIC_API).
extern "C" {
XXH_errorcode XXH3_128bits_update_dispatch(XXH3_state_t* state, const void* input, size_t len);
XXH128_hash_t XXH3_128bits_dispatch(const void* input, size_t len);
XXH64_hash_t XXH3_64bits_dispatch(const void* input, size_t len);
}
namespace {
// Short inputs (a key's fields) stay inline: the call and dispatch would cost more than they save.
constexpr size_t kDispatchBytes = 1024;
}  // namespace

#include "lodgraph/error.hpp"

namespace lodgraph {

std::string Hash128::hex() const {
  char buf[33];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", (unsigned long long)hi, (unsigned long long)lo);
  return buf;
}

Hash128 Hash128::fromHex(std::string_view s) {
  if (s.size() != 32) throw std::invalid_argument("hash must be 32 hex digits");
  auto part = [&](std::string_view p) {
    uint64_t v = 0;
    for (char c : p) {
      int d = (c >= '0' && c <= '9') ? c - '0' : (c >= 'a' && c <= 'f') ? c - 'a' + 10 : -1;
      if (d < 0) throw std::invalid_argument("hash must be 32 hex digits");
      v = v * 16 + d;
    }
    return v;
  };
  return {part(s.substr(16)), part(s.substr(0, 16))};
}

struct Hasher::State {
  XXH3_state_t st;
};

Hasher::Hasher() : s_(std::make_unique<State>()) { XXH3_128bits_reset(&s_->st); }
Hasher::~Hasher() = default;

Hasher& Hasher::addRaw(const void* data, size_t n) {
  if (n >= kDispatchBytes) XXH3_128bits_update_dispatch(&s_->st, data, n);
  else XXH3_128bits_update(&s_->st, data, n);
  return *this;
}
Hasher& Hasher::add(std::string_view bytes) {
  uint64_t n = bytes.size();
  addRaw(&n, sizeof n);
  return addRaw(bytes.data(), bytes.size());
}
Hasher& Hasher::add(uint64_t v) { return addRaw(&v, sizeof v); }
Hasher& Hasher::add(double v) {
  if (v == 0) v = 0;  // fold -0 into +0
  return addRaw(&v, sizeof v);
}
Hasher& Hasher::add(const Hash128& h) {
  add(h.lo);
  return add(h.hi);
}
Hash128 Hasher::digest() const {
  XXH128_hash_t h = XXH3_128bits_digest(&s_->st);
  return {h.low64, h.high64};
}

Hash128 hashBytes(std::string_view bytes) {
  XXH128_hash_t h = bytes.size() >= kDispatchBytes ? XXH3_128bits_dispatch(bytes.data(), bytes.size())
                                                   : XXH3_128bits(bytes.data(), bytes.size());
  return {h.low64, h.high64};
}

uint64_t hash64(std::string_view bytes) {
  return bytes.size() >= kDispatchBytes ? XXH3_64bits_dispatch(bytes.data(), bytes.size())
                                        : XXH3_64bits(bytes.data(), bytes.size());
}

Hash128 hashFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError("cannot read file", path);
  XXH3_state_t st;
  XXH3_128bits_reset(&st);
  std::vector<char> buf(1 << 20);
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) XXH3_128bits_update_dispatch(&st, buf.data(), n);
  bool err = std::ferror(f);
  std::fclose(f);
  if (err) throw InputError("read error", path);
  XXH128_hash_t h = XXH3_128bits_digest(&st);
  return {h.low64, h.high64};
}

}  // namespace lodgraph
