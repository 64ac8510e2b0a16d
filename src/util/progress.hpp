// A progress line on a terminal; silent in pipes and CI.
#pragma once
#include <cstddef>
#include <string>

#include "util/timer.hpp"

namespace wmscene::util {

class Progress {
 public:
  Progress(std::string stage, size_t total);
  ~Progress();
  void step(size_t n = 1);
  void done();

 private:
  std::string stage_;
  size_t total_, count_ = 0;
  bool shown_, finished_ = false;
  Stopwatch clock_;
  double last_ms_ = -1e9;
};

}  // namespace wmscene::util
