// The lodgraph executables' allocator policy, see allocator_policy.hpp.
//
// Why: tbbmalloc caches freed large blocks, but its regular cleanup hands blocks that were not reused "recently"
// (by its own allocation clock) back to the kernel, and the next array of that size is page faulted in again,
// ~10 us per 4 KiB page on the VMs here. A PrefilterReplay of a 280k-face tree (tests/bench BM_Replay/2) allocates
// ~12 MB of output columns and a ~20 MB work array per run: in a process that had run other nodes first (the
// BM_Simplify | BM_Meshopt | BM_Replay filter) each replay took 2,096 page faults and ~22 ms instead of ~3.3 ms.
// Huge objects (>= the threshold) are exempt from that cleanup; tbbmalloc releases them only when it cannot get
// memory from the kernel (it then empties its caches and retries) or on
// scalable_allocation_command(TBBMALLOC_CLEAN_ALL_BUFFERS).
// The cost: a process keeps its freed blocks of >= 8 MiB (including those over 64 MiB, which tbbmalloc by default
// does not cache at all) until it exits, for reuse by later allocations of a similar size. lodgraph's CLI is one
// process per graph run.
#include "allocator_policy.hpp"

#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdlib>

#include <oneapi/tbb/scalable_allocator.h>

namespace lodgraph {
namespace {
constexpr std::size_t kMiB = std::size_t(1) << 20;
constexpr std::size_t kHugeBlockBytes = 8 * kMiB;       // also tbbmalloc's smallest threshold (its maxLargeSize)
constexpr std::size_t kTbbMaxHuge = std::size_t(1) << 40;  // tbbmalloc ignores thresholds above this (maxHugeSize)

std::size_t applyPolicy() {
  if (const auto v = parseHugeThresholdVariable(std::getenv("TBB_MALLOC_SET_HUGE_SIZE_THRESHOLD"))) {
    // The user's value: tbbmalloc reads it itself when it initialises (a scalable_allocation_mode call would win).
    const std::size_t t = std::size_t(*v);
    return t >= kTbbMaxHuge ? 0 : t < kHugeBlockBytes ? kHugeBlockBytes : t;
  }
  return scalable_allocation_mode(TBBMALLOC_SET_HUGE_SIZE_THRESHOLD, std::intptr_t(kHugeBlockBytes)) == TBBMALLOC_OK
             ? kHugeBlockBytes
             : 0;
}
const std::size_t gThreshold = applyPolicy();  // static initialization, before main()
}  // namespace

std::optional<long> parseHugeThresholdVariable(const char* s) {
  if (!s) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  if (errno == ERANGE || v < 0 || end == s) return std::nullopt;
  for (; *end != '\0'; ++end)
    if (!std::isspace(static_cast<unsigned char>(*end))) return std::nullopt;
  return v;
}

std::size_t executableHugeBlockThreshold() { return gThreshold; }

std::string describeAllocatorPolicy() {
  if (gThreshold == 0) return "";
  return "keeps freed blocks >= " +
         (gThreshold % kMiB == 0 ? std::to_string(gThreshold / kMiB) + " MiB" : std::to_string(gThreshold) + " bytes");
}
}  // namespace lodgraph
