// Bounds-checked binary serialization used by every port value type and the cache entry format.
// Little-endian, fixed-width. ByteReader throws std::runtime_error on any overrun, so a truncated
// or corrupt cache entry is detected instead of read past its end.
#pragma once
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace lodgraph {

class ByteWriter {
 public:
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void u8(uint8_t v) { pod(v); }
  void u32(uint32_t v) { pod(v); }
  void u64(uint64_t v) { pod(v); }
  void i64(int64_t v) { pod(v); }
  void f32(float v) { pod(v); }
  void f64(double v) { pod(v); }
  void str(std::string_view s) {
    u64(s.size());
    buf_.append(s.data(), s.size());
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    u64(v.size());
    if (!v.empty()) buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void raw(const void* p, size_t n) { buf_.append(static_cast<const char*>(p), n); }
  const std::string& bytes() const { return buf_; }
  std::string take() { return std::move(buf_); }

 private:
  std::string buf_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view data) : d_(data) {}
  template <class T>
  T pod() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, d_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  uint8_t u8() { return pod<uint8_t>(); }
  uint32_t u32() { return pod<uint32_t>(); }
  uint64_t u64() { return pod<uint64_t>(); }
  int64_t i64() { return pod<int64_t>(); }
  float f32() { return pod<float>(); }
  double f64() { return pod<double>(); }
  std::string str() {
    uint64_t n = u64();
    need(n);
    std::string s(d_.substr(pos_, n));
    pos_ += n;
    return s;
  }
  template <class T>
  std::vector<T> vec(uint64_t maxCount = UINT64_MAX) {
    uint64_t n = u64();
    if (n > maxCount || n > (d_.size() - pos_) / (sizeof(T) ? sizeof(T) : 1)) throw std::runtime_error("corrupt data: array length out of range");
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), d_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return v;
  }
  std::string_view rawView(size_t n) {
    need(n);
    auto s = d_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  size_t remaining() const { return d_.size() - pos_; }
  bool atEnd() const { return pos_ == d_.size(); }
  void expectEnd() const {
    if (!atEnd()) throw std::runtime_error("corrupt data: trailing bytes");
  }

 private:
  void need(uint64_t n) const {
    if (n > d_.size() - pos_) throw std::runtime_error("corrupt data: unexpected end");
  }
  std::string_view d_;
  size_t pos_ = 0;
};

}  // namespace lodgraph
