#pragma once
// The lodgraph executables' allocator policy (allocator_policy.cpp, compiled into every executable that links the
// lodgraph_allocator target with tbbmalloc, see CMakeLists.txt). The libraries never set it: a host application
// keeps its own allocator and policy.
#include <cstddef>
#include <optional>
#include <string>

namespace lodgraph {
// tbbmalloc's "huge object" threshold in effect in this process, in bytes: freed blocks of at least this size are
// kept for reuse instead of being returned to the kernel by tbbmalloc's regular (age-based) cleanup; 0: none
// (tbbmalloc's own default). 8 MiB unless TBB_MALLOC_SET_HUGE_SIZE_THRESHOLD holds a value tbbmalloc accepts (then
// that value as tbbmalloc applies it: raised to 8 MiB, its smallest; 0 from 1 TiB on, which it ignores). Set
// before main(). The value is before tbbmalloc's rounding up to its 512 KiB size bins.
std::size_t executableHugeBlockThreshold();

// TBB_MALLOC_SET_HUGE_SIZE_THRESHOLD as tbbmalloc parses it (tbb::detail::r1::GetIntegralEnvironmentVariable:
// strtol base 10, at least one digit, trailing white space allowed, no overflow, not negative); nullopt: unset or
// refused. Exposed for the tests.
std::optional<long> parseHugeThresholdVariable(const char* value);

// "keeps freed blocks >= 8 MiB" for `lodgraph --version`, or "" when the threshold is 0.
std::string describeAllocatorPolicy();
}  // namespace lodgraph
