// Shared helpers for lodgraph tests.
#pragma once
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace lodgraph::test {

inline std::string sharedDir() {
  if (const char* e = std::getenv("LODGRAPH_SHARED_DIR")) return e;
  return LODGRAPH_SHARED_DIR;
}

inline std::string assetPath(const std::string& rel) { return sharedDir() + "/assets/" + rel; }

// The benchmarks' large assets, not in ../shared (e.g. oak_film/oak_film.obj, the ~280k-triangle eztree oak):
// $LODGRAPH_BENCH_ASSETS/rel, default <source>/../bench_assets/rel.
inline std::string benchAssetPath(const std::string& rel) {
  const char* e = std::getenv("LODGRAPH_BENCH_ASSETS");
  return (e ? std::string(e) : std::string(LODGRAPH_SOURCE_DIR) + "/../bench_assets") + "/" + rel;
}

// A fresh empty temporary directory, removed by the destructor.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    auto base = std::filesystem::temp_directory_path();
    for (int i = 0;; ++i) {
      path = base / ("lodgraph_test_" + std::to_string(::getpid()) + "_" + std::to_string(i) + "_" +
                     std::to_string(std::rand()));
      if (std::filesystem::create_directories(path)) break;
    }
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string str() const { return path.string(); }
  std::string operator/(const std::string& n) const { return (path / n).string(); }
};

// A whole file's bytes ("" if unreadable).
inline std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
// Writes bytes to a file, creating its parent directories.
inline void spit(const std::string& p, const std::string& s) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(p).parent_path(), ec);
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << s;
}

}  // namespace lodgraph::test

// Skip visibly (naming the missing folder) when ../shared is not beside the checkout. In CI it
// is always present, so these tests always run there.
#define LODGRAPH_REQUIRE_SHARED(rel)                                                          \
  do {                                                                                        \
    std::string _p = ::lodgraph::test::sharedDir() + "/" + (rel);                            \
    if (!std::filesystem::exists(_p)) GTEST_SKIP() << "missing folder " << _p << " (../shared not present)"; \
  } while (0)
