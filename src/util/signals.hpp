// SIGINT / SIGTERM as a flag checked at safe points (frame boundaries), so long runs stop
// cleanly: outputs flushed, saved files whole.
#pragma once

namespace wmscene::util {

// Installs the handlers (idempotent).
void install_stop_handlers();
// The signal received (SIGINT or SIGTERM), 0 when none.
int stop_signal();
inline bool stop_requested() { return stop_signal() != 0; }
// Forgets the signal received (a test, or a program that handled the stop and goes on).
void clear_stop();
// 128 + signal (130 for SIGINT, 143 for SIGTERM), for main()'s exit code.
int stop_exit_code();

}  // namespace wmscene::util
