// The lodgraph executables' allocator policy, see allocator_policy.hpp.
//
// Why: tbbmalloc caches freed large blocks, but its regular cleanup hands blocks that were not reused "recently"
// (measured in its own allocation clock) back to the kernel, and the next array of that size is page faulted in
// again, ~10 us per 4 KiB page on the VMs here. A PrefilterReplay of a 280k-face tree (tests/bench BM_Replay/2)
// re-allocates ~12 MB of output columns per run: in a process that had run other nodes first (the full BM_Simplify |
// BM_Meshopt | BM_Replay filter) each replay took 2,096 faults, 21 ms instead of 3.3 ms. Huge objects (>= the
// threshold) are exempt from that cleanup; they are released when the allocator cannot get memory from the kernel
// (tbbmalloc then empties its caches and retries) or on scalable_allocation_command(TBBMALLOC_CLEAN_ALL_BUFFERS).
// The cost: a process holds its large blocks until it exits, as jemalloc's and tcmalloc's defaults do for a batch
// run; lodgraph's CLI is one process per graph run.
#include "allocator_policy.hpp"

#include <cstdlib>

#include <oneapi/tbb/scalable_allocator.h>

namespace lodgraph {
namespace {
constexpr std::size_t kHugeBlockBytes = std::size_t(8) << 20;

std::size_t applyPolicy() {
  if (const char* env = std::getenv("TBB_MALLOC_SET_HUGE_SIZE_THRESHOLD")) {
    char* end = nullptr;
    const unsigned long long v = std::strtoull(env, &end, 10);
    if (end != env && *end == '\0') return std::size_t(v);  // the user's choice, read by tbbmalloc itself
  }
  scalable_allocation_mode(TBBMALLOC_SET_HUGE_SIZE_THRESHOLD, intptr_t(kHugeBlockBytes));
  return kHugeBlockBytes;
}
const std::size_t gThreshold = applyPolicy();  // static initialization, before main()
}  // namespace

std::size_t executableHugeBlockThreshold() { return gThreshold; }
}  // namespace lodgraph
