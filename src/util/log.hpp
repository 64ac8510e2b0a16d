// Logging: spdlog on stderr, one logger for the whole library.
#pragma once
#include <spdlog/spdlog.h>

namespace wmscene::util {

// The library's logger (stderr, "[wmscene] [level] message").
spdlog::logger& log();

// "quiet" -> warnings only, "info" (default), "debug".
void set_log_level(const std::string& level);

// True when stderr is a terminal (progress is shown only then).
bool stderr_is_terminal();

}  // namespace wmscene::util
