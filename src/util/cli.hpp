// The command-line parse step every executable shares (CLI11, header-only).
#pragma once
#include <CLI/CLI.hpp>
#include <cstdio>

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

}  // namespace wmscene::util
