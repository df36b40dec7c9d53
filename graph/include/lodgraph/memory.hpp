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
#include <cstring>
#include <new>
#include <type_traits>

namespace lodgraph {

constexpr size_t kHugePageBytes = size_t(2) << 20;

// Advises the kernel to back the whole 2 MiB pages inside [p, p + bytes) with transparent huge pages (Linux
// madvise(MADV_HUGEPAGE); a no-op elsewhere and where THP is off or "never"). Only memory not yet touched is
// affected. Returns true if advice was given (some whole aligned 2 MiB page lies inside the range).
bool adviseHugePages(void* p, size_t bytes);

// std::allocator for large per-element arrays (per-face attribute columns, replay buffers, the connectivity
// builder's halfedges): a request of at least kHugePageBytes gets a 2 MiB-aligned start inside a plain block 2 MiB
// larger (the block's own address is kept just before the start), and its whole 2 MiB pages are advised
// (adviseHugePages): all of it but the tail after its last whole page is then faulted 2 MiB at a time. The block is
// an ordinary unaligned request to the allocator, which recycles it like any other (tbbmalloc did not recycle
// 2 MiB-aligned requests: fresh memory on every use). Nothing is rounded up: the untouched head and tail of the
// block cost address space, not memory. Smaller requests are plain operator new. Stateless: instances are equal.
template <class T>
struct LargeArrayAllocator {
  static_assert(alignof(T) <= __STDCPP_DEFAULT_NEW_ALIGNMENT__, "plain operator new alignment");
  using value_type = T;
  LargeArrayAllocator() noexcept = default;
  template <class U>
  LargeArrayAllocator(const LargeArrayAllocator<U>&) noexcept {}
  T* allocate(size_t n) {
    if (n > (size_t(-1) - 2 * kHugePageBytes) / sizeof(T)) throw std::bad_array_new_length();
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugePageBytes) return static_cast<T*>(::operator new(bytes));
    char* raw = static_cast<char*>(::operator new(bytes + kHugePageBytes + kHeader));
    const uintptr_t a = (reinterpret_cast<uintptr_t>(raw) + kHeader + kHugePageBytes - 1) & ~uintptr_t(kHugePageBytes - 1);
    char* p = reinterpret_cast<char*>(a);
    std::memcpy(p - sizeof(char*), &raw, sizeof(char*));
    adviseHugePages(p, bytes);
    return reinterpret_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) noexcept {
    if (n * sizeof(T) < kHugePageBytes) return ::operator delete(p);
    char* raw;
    std::memcpy(&raw, reinterpret_cast<char*>(p) - sizeof(char*), sizeof(char*));
    ::operator delete(raw);
  }
  template <class U>
  bool operator==(const LargeArrayAllocator<U>&) const noexcept {
    return true;
  }

 private:
  static constexpr size_t kHeader = 64;  // room for the block address before the aligned start
};

// LargeArrayAllocator whose value-less construct() default-initializes: vector::resize(n) then leaves trivial
// elements (plain records) as they are instead of zeroing them, for arrays whose user writes every element it
// adds before reading it (the connectivity builder's copied halfedge ranges).
template <class T>
struct LargeArrayAllocatorNoInit : LargeArrayAllocator<T> {
  template <class U>
  struct rebind {
    using other = LargeArrayAllocatorNoInit<U>;
  };
  LargeArrayAllocatorNoInit() noexcept = default;
  template <class U>
  LargeArrayAllocatorNoInit(const LargeArrayAllocatorNoInit<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(static_cast<Args&&>(args)...);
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
