// Run-time loading of node plugins with an ABI check.
#include "lodgraph/plugin.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <set>
#include <sstream>

namespace lodgraph {

namespace fs = std::filesystem;

void loadPlugin(const std::string& path, NodeRegistry& registry) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::set<std::string> files;
    for (auto& e : fs::directory_iterator(path, ec))
      if (e.path().extension() == ".so") files.insert(e.path().string());
    for (auto& f : files) loadPlugin(f, registry);
    return;
  }
  if (!fs::is_regular_file(path, ec)) throw InputError("plugin not found", path);
  static std::set<std::string> loaded;
  std::string canon = fs::canonical(path, ec).string();
  if (loaded.count(canon)) return;
  void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!h) throw InputError(std::string("cannot load plugin: ") + dlerror(), path);
  using AbiFn = int (*)();
  using RegFn = void (*)(NodeRegistry*);
  auto abi = reinterpret_cast<AbiFn>(dlsym(h, "lodgraph_plugin_abi"));
  auto reg = reinterpret_cast<RegFn>(dlsym(h, "lodgraph_register_plugin"));
  if (!abi || !reg) {
    dlclose(h);
    throw InputError("not a lodgraph plugin (missing lodgraph_plugin_abi / lodgraph_register_plugin; use LODGRAPH_PLUGIN)", path);
  }
  int v = abi();
  if (v != LODGRAPH_PLUGIN_ABI) {
    dlclose(h);
    throw InputError("plugin ABI mismatch: built for lodgraph plugin ABI " + std::to_string(v) + ", this lodgraph has ABI " +
                         std::to_string(LODGRAPH_PLUGIN_ABI) + " (rebuild the plugin against this lodgraph)",
                     path);
  }
  registry.setCurrentPlugin(canon);
  try {
    reg(&registry);
  } catch (const std::exception& e) {
    registry.setCurrentPlugin("");
    throw InputError(std::string("plugin registration failed: ") + e.what(), path);
  }
  registry.setCurrentPlugin("");
  loaded.insert(canon);  // the library stays loaded for the life of the process
}

void loadPluginPath(const std::string& searchPath, NodeRegistry& registry) {
  std::stringstream ss(searchPath);
  std::string item;
  while (std::getline(ss, item, ':'))
    if (!item.empty()) loadPlugin(item, registry);
}

}  // namespace lodgraph
