#include "lodgraph/lodgraph.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <cstring>

namespace lodgraph {
const char* versionString() { return LODGRAPH_VERSION_STRING; }

const char* allocatorName() {
  // &malloc is bound to the first definition in the process's lookup order: the proxy's if it replaced glibc's.
  void* (*m)(size_t) = &std::malloc;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(m), &info) && info.dli_fname) {
    if (std::strstr(info.dli_fname, "tbbmalloc")) return "tbbmalloc";
    if (std::strstr(info.dli_fname, "jemalloc")) return "jemalloc";
  }
  return "system";
}
}  // namespace lodgraph
