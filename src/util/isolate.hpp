// Runs a function in a forked child process, so that a crash, a hang or memory corruption while
// it works (e.g. inside libhdf5 on a hostile file) cannot take the caller down. The child writes
// the bytes the function returned (or the message of the util::Error it threw) into an
// anonymous shared-memory file and _exit()s; the parent waits with a deadline, reaps the child,
// maps the bytes (no copy) and turns every failure into an InputError naming the file: killed by
// a signal, non-zero exit, timeout, a missing, truncated or oversized result. The parent must
// still treat the bytes as hostile (decode them with util/wire.hpp and validate what they hold):
// the child may have been taken over. It runs with the caller's user and rights (no sandbox):
// this contains crashes and corruption inside the child, not an exploit that escapes it.
//
// Fork caveats: only the calling thread exists in the child, so call this before the process
// starts threads (thread pools, OpenCL) or while no other thread can hold a lock the function
// needs (the allocator, the logger); our executables load models and features at startup,
// before any thread. Do not call it from two threads at once (each child would inherit the
// other's descriptors). The child never runs atexit handlers or flushes stdio buffers it
// inherited (_exit), so the parent's open files and pending output stay the parent's; its
// stdin and stdout are /dev/null, its stderr is captured (bounded) and its first line logged at
// debug level. SIGCHLD must not be ignored (SIG_IGN) in the parent.
#pragma once
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

namespace wmscene::util {

struct IsolateOptions {
  double timeout_s = 30.0;                       // the child is killed after this (> 0)
  size_t max_result_bytes = size_t(16) << 30;    // a larger result is refused
  size_t max_stderr_bytes = size_t(64) << 10;    // the child's stderr kept; the rest dropped
  std::string reader = "the reader";             // names the child in messages
  // When set, receives the child's captured stderr (the fuzz targets look for sanitizer
  // reports in it).
  std::string* child_stderr = nullptr;
  void Check() const;
};

// The bytes a child returned: a read-only mapping of the memory it wrote them to.
class IsolatedResult {
 public:
  IsolatedResult() = default;
  IsolatedResult(IsolatedResult&& o) noexcept;
  IsolatedResult& operator=(IsolatedResult&& o) noexcept;
  IsolatedResult(const IsolatedResult&) = delete;
  IsolatedResult& operator=(const IsolatedResult&) = delete;
  ~IsolatedResult();
  std::string_view bytes() const { return {data_, size_}; }  // 8-byte aligned
  std::string str() const { return std::string(bytes()); }

 private:
  friend IsolatedResult run_isolated_stream(const std::string&,
                                            const std::function<void(const std::function<void(const char*, size_t)>&)>&,
                                            const IsolateOptions&);
  void* map_ = nullptr;
  size_t map_len_ = 0;
  const char* data_ = nullptr;
  size_t size_ = 0;
};

// Runs fn in a child process and returns what it returned. what: the file (or thing) the child
// works on, the start of every message. A util::InputError / util::Error thrown by fn is thrown
// again here with its message (any other exception becomes an InputError); every failure of the
// child itself is an InputError "<what>: <reader> crashed on this file: signal 11 (...)" etc.
// Leaves no child process and no file descriptor behind, whatever happens.
IsolatedResult run_isolated(const std::string& what, const std::function<std::string()>& fn,
                            const IsolateOptions& options = {});

// The same where fn writes its result in pieces through out (straight into the shared memory
// file: no copy of the whole result in the child; e.g. a util::wire::Writer with out as sink).
// Whatever fn wrote before it threw is dropped.
using ResultSink = std::function<void(const char* data, size_t n)>;
IsolatedResult run_isolated_stream(const std::string& what, const std::function<void(const ResultSink&)>& fn,
                                   const IsolateOptions& options = {});

}  // namespace wmscene::util
