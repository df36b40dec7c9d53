#include "lodgraph/memory.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace lodgraph {

bool adviseHugePages(void* p, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (!p) return false;
  const uintptr_t a = reinterpret_cast<uintptr_t>(p);
  const uintptr_t lo = (a + kHugePageBytes - 1) & ~uintptr_t(kHugePageBytes - 1);
  const uintptr_t hi = (a + bytes) & ~uintptr_t(kHugePageBytes - 1);
  if (bytes < kHugePageBytes || hi <= lo) return false;
  // Advice only: a failure (EINVAL where THP is compiled out) leaves the memory as it was.
  return madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE) == 0;
#else
  (void)p, (void)bytes;
  return false;
#endif
}

}  // namespace lodgraph
