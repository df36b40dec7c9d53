// Large fresh arrays: their first-touch cost, and an allocator that lowers it.
// A first write to fresh anonymous memory page faults once per page. On the VMs here that is ~9 us per 4 KiB page
// (16 MiB: 36 ms, 4,096 faults) against ~0.9 ms for the same 16 MiB in 2 MiB transparent huge pages (8 faults).
// The kernel backs a region with those on first touch when THP is "always", or "madvise" and the region is
// advised (MADV_HUGEPAGE). tbbmalloc, the executables' allocator, uses them only in the "always" mode (its
// TBB_MALLOC_USE_HUGE_PAGES checks for it), so under "madvise" (these VMs' setting) large per-element arrays are
// advised here. Where the allocator recycles a block that is already resident, nothing changes.
#pragma once
#include <cstddef>
#include <cstdint>
#include <new>
#include <type_traits>

namespace lodgraph {

constexpr size_t kHugePageBytes = size_t(2) << 20;

// Advises the kernel to back the whole 2 MiB pages inside [p, p + bytes) with transparent huge pages (Linux
// madvise(MADV_HUGEPAGE); a no-op elsewhere and where THP is off or "never"). Only memory not yet touched is
// affected. Returns true if advice was given (some whole aligned 2 MiB page lies inside the range).
bool adviseHugePages(void* p, size_t bytes);

// std::allocator for large per-element arrays (per-face attribute columns, replay buffers): a request of at least
// kHugePageBytes is aligned to 2 MiB and advised (adviseHugePages), so that all of it but the tail after its last
// whole 2 MiB page is faulted in 2 MiB at a time. The size is not rounded up (no resident memory beyond the
// request's own pages); smaller requests are plain operator new. Stateless: all instances are equal.
template <class T>
struct LargeArrayAllocator {
  using value_type = T;
  LargeArrayAllocator() noexcept = default;
  template <class U>
  LargeArrayAllocator(const LargeArrayAllocator<U>&) noexcept {}
  T* allocate(size_t n) {
    if (n > size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugePageBytes) return static_cast<T*>(::operator new(bytes, std::align_val_t(alignof(T))));
    void* p = ::operator new(bytes, std::align_val_t(kHugePageBytes));
    adviseHugePages(p, bytes);
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) noexcept {
    const size_t bytes = n * sizeof(T);
    ::operator delete(p, bytes < kHugePageBytes ? std::align_val_t(alignof(T)) : std::align_val_t(kHugePageBytes));
  }
  template <class U>
  bool operator==(const LargeArrayAllocator<U>&) const noexcept {
    return true;
  }
};

// An uninitialized array of n trivially copyable T from LargeArrayAllocator (every element is written before it
// is read by its user), freed on destruction.
template <class T>
class LargeBuffer {
  static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>);

 public:
  explicit LargeBuffer(size_t n) : n_(n), p_(n ? LargeArrayAllocator<T>().allocate(n) : nullptr) {}
  ~LargeBuffer() {
    if (p_) LargeArrayAllocator<T>().deallocate(p_, n_);
  }
  LargeBuffer(const LargeBuffer&) = delete;
  LargeBuffer& operator=(const LargeBuffer&) = delete;
  T* data() { return p_; }
  size_t size() const { return n_; }

 private:
  size_t n_;
  T* p_;
};

}  // namespace lodgraph
