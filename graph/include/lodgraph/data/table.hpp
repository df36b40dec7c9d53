// Table: structured data on a port (stats, per-face debugging fields, manifests) as JSON.
// Serialized as CBOR so numbers round-trip exactly.
#pragma once
#include <memory>
#include <nlohmann/json.hpp>

#include "lodgraph/bytes.hpp"
#include "lodgraph/value.hpp"

namespace lodgraph {

struct Table {
  nlohmann::json data = nlohmann::json::object();
};

void serializeTable(const Table& t, ByteWriter& w);
std::shared_ptr<const Table> deserializeTable(ByteReader& r);

LODGRAPH_VALUE_TYPE(Table, "Table");

}  // namespace lodgraph
