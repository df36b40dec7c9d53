// lodgraph error convention (pbrt-v4 style: every error carries its location).
//
// Inside nodes, throw one of these (or any std::exception). The graph boundary (the engine) turns
// them into located errors naming the node's JSON pointer. Exit codes are part of the CLI contract:
//   0 ok, 1 usage, 2 invalid graph or input, 3 compute failure, 4 output failure, 130 interrupted.
#pragma once
#include <stdexcept>
#include <string>
#include <vector>

namespace lodgraph {

enum ExitCode : int {
  kExitOk = 0,
  kExitUsage = 1,
  kExitInvalid = 2,
  kExitCompute = 3,
  kExitOutput = 4,
  kExitInterrupted = 130,
};

// Base of all lodgraph errors. `where` is a JSON pointer ("/nodes/read/params/path") or a
// file location ("tree.obj:12"); the message says what was expected.
class Error : public std::runtime_error {
 public:
  Error(int exitCode, std::string where, const std::string& what)
      : std::runtime_error(what), exitCode_(exitCode), where_(std::move(where)) {}
  int exitCode() const { return exitCode_; }
  const std::string& where() const { return where_; }
  // "where: what" (or just "what" when no location is known).
  std::string located() const { return where_.empty() ? std::string(what()) : where_ + ": " + what(); }

 private:
  int exitCode_;
  std::string where_;
};

// Bad input data (a file that cannot be read, a malformed mesh, a missing texture): exit 2.
class InputError : public Error {
 public:
  explicit InputError(const std::string& what, std::string where = {})
      : Error(kExitInvalid, std::move(where), what) {}
};

// Bad parameter value discovered at compute time: exit 2.
class ParamError : public Error {
 public:
  ParamError(const std::string& param, const std::string& what) : Error(kExitInvalid, "params/" + param, what) {}
};

// A computation that failed for another reason (resource limit, numerical failure): exit 3.
class ComputeError : public Error {
 public:
  explicit ComputeError(const std::string& what, std::string where = {})
      : Error(kExitCompute, std::move(where), what) {}
};

// Writing an output failed (disk full, permission): exit 4.
class OutputError : public Error {
 public:
  explicit OutputError(const std::string& what, std::string where = {})
      : Error(kExitOutput, std::move(where), what) {}
};

// Thrown by Interrupter::checkpoint() when the run is cancelled (Ctrl-C): exit 130.
class Cancelled : public Error {
 public:
  Cancelled() : Error(kExitInterrupted, {}, "interrupted") {}
};

// A list of validation problems, each with its JSON pointer. Thrown before anything runs.
struct Diagnostic {
  std::string pointer;  // JSON pointer into the graph document, e.g. "/nodes/simplify3/params/resolution"
  std::string message;  // what was expected / what is wrong
  std::string str() const { return pointer.empty() ? message : pointer + ": " + message; }
};

class ValidationError : public Error {
 public:
  explicit ValidationError(std::vector<Diagnostic> diags, std::string file = {})
      : Error(kExitInvalid, std::move(file), summarize(diags)), diags_(std::move(diags)) {}
  const std::vector<Diagnostic>& diagnostics() const { return diags_; }

 private:
  static std::string summarize(const std::vector<Diagnostic>& d) {
    return d.empty() ? std::string("invalid graph") : d.front().str() + (d.size() > 1 ? " (and " + std::to_string(d.size() - 1) + " more)" : "");
  }
  std::vector<Diagnostic> diags_;
};

}  // namespace lodgraph
