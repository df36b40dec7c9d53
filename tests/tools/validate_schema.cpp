// Validates JSON documents against a JSON Schema (draft-07) with valijson, a third-party
// validator independent of lodgraph's own validation. Usage: validate_schema SCHEMA DOC...
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: validate_schema SCHEMA DOC...\n";
    return 1;
  }
  auto load = [](const char* p) {
    std::ifstream in(p);
    if (!in) throw std::runtime_error(std::string("cannot read ") + p);
    return nlohmann::json::parse(in);
  };
  int bad = 0;
  try {
    nlohmann::json schemaDoc = load(argv[1]);
    valijson::Schema schema;
    valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
    valijson::adapters::NlohmannJsonAdapter sa(schemaDoc);
    parser.populateSchema(sa, schema);
    valijson::Validator validator;
    for (int i = 2; i < argc; ++i) {
      nlohmann::json doc = load(argv[i]);
      valijson::adapters::NlohmannJsonAdapter da(doc);
      valijson::ValidationResults results;
      if (!validator.validate(schema, da, &results)) {
        ++bad;
        std::cerr << argv[i] << ": INVALID\n";
        valijson::ValidationResults::Error err;
        while (results.popError(err)) {
          std::string ctx;
          for (auto& c : err.context) ctx += c;
          std::cerr << "  " << ctx << ": " << err.description << "\n";
        }
      } else {
        std::cout << argv[i] << ": valid\n";
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  return bad ? 1 : 0;
}
