// The command-line parse step every executable shares (CLI11, header-only).
#pragma once
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <stdexcept>
#include <string>

namespace wmscene::util {

// Parses argv into app. Returns true to go on; otherwise sets exit_code: 0 after --help
// (printed), 2 after bad usage, with one line "<program>: error: <what> (see --help)".
inline bool parse_command_line(CLI::App& app, int argc, char** argv, const char* program, int& exit_code) {
  try {
    app.parse(argc, argv);
    return true;
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {
      exit_code = app.exit(e);
    } else {
      std::fprintf(stderr, "%s: error: %s (see --help)\n", program, e.what());
      exit_code = 2;
    }
    return false;
  }
}

// v as a number when the whole of v is one (std::stod's syntax, so "inf" and "nan" too); nullopt
// otherwise. For option values that CLI11 reads as strings (a word or a number).
inline std::optional<double> whole_number(const std::string& v) {
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != v.size()) return std::nullopt;
  return x;
}

}  // namespace wmscene::util
