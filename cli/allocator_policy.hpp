#pragma once
// The lodgraph executables' allocator policy (cli/allocator_policy.cpp, compiled into every executable that links
// the lodgraph_allocator target with tbbmalloc, see CMakeLists.txt). The libraries never set it: a host
// application keeps its own allocator and policy.
#include <cstddef>

namespace lodgraph {
// Blocks of at least this many bytes are tbbmalloc "huge" objects: kept for reuse by the allocator instead of being
// returned to the kernel by its regular (age-based) cleanup. 8 MiB (tbbmalloc's smallest allowed value), or the
// value of TBB_MALLOC_SET_HUGE_SIZE_THRESHOLD when that is set (then tbbmalloc reads it itself). Set before main().
std::size_t executableHugeBlockThreshold();
}  // namespace lodgraph
