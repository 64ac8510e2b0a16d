#include "util/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <unistd.h>

#include "util/error.hpp"

namespace wmscene::util {

spdlog::logger& log() {
  static std::shared_ptr<spdlog::logger> logger = [] {
    auto l = spdlog::stderr_color_mt("wmscene");
    l->set_pattern("[%n] [%l] %v");
    return l;
  }();
  return *logger;
}

void set_log_level(const std::string& level) {
  if (level == "quiet") log().set_level(spdlog::level::warn);
  else if (level == "info") log().set_level(spdlog::level::info);
  else if (level == "debug") log().set_level(spdlog::level::debug);
  else throw InputError("--log-level: '" + level + "' is not one of quiet, info, debug");
}

bool stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

}  // namespace wmscene::util
