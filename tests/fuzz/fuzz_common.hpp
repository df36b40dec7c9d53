// Shared helpers of the libFuzzer targets (issue 9): what counts as a clean rejection.
//
// A target feeds arbitrary bytes to a reader. The reader must either succeed or throw one of
// lodgraph's documented errors (lodgraph::Error and its subclasses: InputError, ValidationError,
// ...) or, for the byte-level deserializers, std::runtime_error (value.hpp: "throws
// std::runtime_error on corrupt data"). Anything else escaping — std::bad_alloc from an
// unchecked size, std::length_error, std::out_of_range from .at(), nlohmann's own exceptions — is
// a bug and aborts, so libFuzzer records it as a crash (as it does ASan/UBSan reports).
#pragma once
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <string>

#include "lodgraph/error.hpp"

namespace lodgraph::fuzz {

[[noreturn]] inline void unexpected(const char* what, const char* kind) {
  std::fprintf(stderr, "fuzz: unexpected %s escaped the reader: %s\n", kind, what);
  std::abort();
}

// Runs f; documented errors are a clean rejection, anything else aborts. `allowRuntimeError`:
// plain std::runtime_error is the documented failure (ByteReader, Value deserializers).
template <class F>
void expectCleanFailure(F&& f, bool allowRuntimeError) {
  try {
    f();
  } catch (const lodgraph::Error&) {
  } catch (const std::bad_alloc& e) {
    unexpected(e.what(), "std::bad_alloc");
  } catch (const std::logic_error& e) {  // length_error, out_of_range, invalid_argument, ...
    unexpected(e.what(), "std::logic_error");
  } catch (const std::runtime_error& e) {
    if (!allowRuntimeError) unexpected(e.what(), "std::runtime_error (not a lodgraph::Error)");
  } catch (const std::exception& e) {
    unexpected(e.what(), "std::exception");
  }
}

}  // namespace lodgraph::fuzz
