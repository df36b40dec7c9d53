#include "lodgraph/value.hpp"

#include <atomic>
#include <stdexcept>

namespace lodgraph {

void registerCoreValueTypes();  // data.cpp

ValueTypeRegistry& ValueTypeRegistry::instance() {
  static ValueTypeRegistry r;
  static std::atomic<bool> started{false};
  if (!started.exchange(true)) registerCoreValueTypes();  // re-entrant calls see started == true
  return r;
}

const ValueType& ValueTypeRegistry::add(ValueType t) {
  std::lock_guard<std::mutex> lock(m_);
  auto it = byName_.find(t.name);
  if (it != byName_.end()) {
    if (it->second->cppType != t.cppType)
      throw std::invalid_argument("value type '" + t.name + "' registered twice with different C++ types");
    return *it->second;
  }
  auto p = std::make_unique<ValueType>(std::move(t));
  const ValueType* raw = p.get();
  byType_[raw->cppType] = raw;
  byName_[raw->name] = std::move(p);
  return *raw;
}

const ValueType* ValueTypeRegistry::find(const std::string& name) const {
  std::lock_guard<std::mutex> lock(m_);
  auto it = byName_.find(name);
  return it == byName_.end() ? nullptr : it->second.get();
}

const ValueType* ValueTypeRegistry::find(std::type_index t) const {
  std::lock_guard<std::mutex> lock(m_);
  auto it = byType_.find(t);
  return it == byType_.end() ? nullptr : it->second;
}

std::vector<const ValueType*> ValueTypeRegistry::all() const {
  std::lock_guard<std::mutex> lock(m_);
  std::vector<const ValueType*> v;
  for (auto& [k, t] : byName_) v.push_back(t.get());
  return v;
}

}  // namespace lodgraph
