// Type-erased port values and the registry of port value types.
//
// Every value that flows along an edge has a registered ValueType: a name used in port tables and
// graph validation, and a serializer so the on-disk cache can store it. Value types are registered
// by the library that defines them (graph/ registers the shared data types; plugins may add more).
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <typeindex>

#include "lodgraph/bytes.hpp"

namespace lodgraph {

struct ValueType {
  std::string name;  // e.g. "Mesh", "Volume", "Table"
  std::string doc;
  std::type_index cppType = typeid(void);
  std::function<void(const void*, ByteWriter&)> serialize;
  // Must validate what it reads; throws std::runtime_error on corrupt data.
  std::function<std::shared_ptr<const void>(ByteReader&)> deserialize;
  // Approximate resident size in bytes (for the in-memory LRU budget).
  std::function<size_t(const void*)> memoryBytes;
};

// A value on a port: its type plus shared immutable data.
struct Value {
  const ValueType* type = nullptr;
  std::shared_ptr<const void> data;
  explicit operator bool() const { return type && data; }
  template <class T>
  std::shared_ptr<const T> as() const {
    return std::static_pointer_cast<const T>(data);
  }
};

class ValueTypeRegistry {
 public:
  static ValueTypeRegistry& instance();
  // Registers a value type; re-registering the same name with the same C++ type is a no-op.
  const ValueType& add(ValueType t);
  const ValueType* find(const std::string& name) const;
  const ValueType* find(std::type_index t) const;
  std::vector<const ValueType*> all() const;

 private:
  mutable std::mutex m_;
  std::map<std::string, std::unique_ptr<ValueType>> byName_;
  std::map<std::type_index, const ValueType*> byType_;
};

// Specialize (via LODGRAPH_VALUE_TYPE in the type's header) to name the C++ type's value type.
template <class T>
struct ValueTypeName;

#define LODGRAPH_VALUE_TYPE(CppType, Name)             \
  template <>                                          \
  struct ValueTypeName<CppType> {                      \
    static constexpr const char* value = Name;         \
  }

// Helper to register a C++ type with serialize/deserialize free functions.
template <class T>
const ValueType& registerValueType(std::string doc, void (*ser)(const T&, ByteWriter&),
                                   std::shared_ptr<const T> (*de)(ByteReader&),
                                   size_t (*mem)(const T&)) {
  ValueType t;
  t.name = ValueTypeName<T>::value;
  t.doc = std::move(doc);
  t.cppType = typeid(T);
  t.serialize = [ser](const void* p, ByteWriter& w) { ser(*static_cast<const T*>(p), w); };
  t.deserialize = [de](ByteReader& r) -> std::shared_ptr<const void> { return de(r); };
  t.memoryBytes = [mem](const void* p) { return mem(*static_cast<const T*>(p)); };
  return ValueTypeRegistry::instance().add(std::move(t));
}

}  // namespace lodgraph
