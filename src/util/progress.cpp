#include "util/progress.hpp"

#include <cstdio>

#include "util/log.hpp"

namespace wmscene::util {

Progress::Progress(std::string stage, size_t total)
    : stage_(std::move(stage)), total_(total), shown_(stderr_is_terminal()) {}

Progress::~Progress() {
  if (!finished_ && shown_ && count_ > 0) std::fprintf(stderr, "\n");
}

void Progress::step(size_t n) {
  count_ += n;
  if (!shown_) return;
  const double now = clock_.ms();
  if (now - last_ms_ < 100 && count_ < total_) return;
  last_ms_ = now;
  std::fprintf(stderr, "\r%s: %zu/%zu (%.1f s)", stage_.c_str(), count_, total_, now / 1000.0);
  std::fflush(stderr);
}

void Progress::done() {
  if (shown_ && !finished_ && count_ > 0) std::fprintf(stderr, "\n");
  finished_ = true;
}

}  // namespace wmscene::util
