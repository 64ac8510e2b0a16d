// Errors of the library. Exceptions inside; exit codes only in main():
//   InputError   -> exit 2 (bad usage, bad input file, bad option or parameter)
//   Error (other)-> exit 1 (failure while working)
// Every message names the file, field or option at fault.
#pragma once
#include <stdexcept>
#include <string>

namespace wmscene::util {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Bad input or usage: the caller gave something we cannot honour.
class InputError : public Error {
 public:
  using Error::Error;
};

// The work was stopped by SIGINT / SIGTERM (util/signals.hpp) before it finished, e.g. a
// model load whose reader child was killed on Ctrl-C. main() exits with 128 + signal().
class Interrupted : public Error {
 public:
  Interrupted(const std::string& message, int signal) : Error(message), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

// Throws InputError("<what>: <why>") unless cond holds.
inline void require(bool cond, const std::string& what, const std::string& why) {
  if (!cond) throw InputError(what + ": " + why);
}

// Maps an exception to the process exit code of DESIGN.md (0 done, 1 failure, 2 bad input,
// 128 + signal for Interrupted).
int exit_code_for(const std::exception& e);

// Runs body, prints "<program>: error: <message>" on failure and returns the exit code.
template <class F>
int run_main(const char* program, F&& body);

}  // namespace wmscene::util

#include "util/error_inl.hpp"
