#include "util/signals.hpp"

#include <csignal>

namespace wmscene::util {

namespace {
volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_stop(int sig) { g_signal = sig; }
}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int stop_signal() { return g_signal; }
void clear_stop() { g_signal = 0; }
int stop_exit_code() { return g_signal ? 128 + g_signal : 0; }

}  // namespace wmscene::util
