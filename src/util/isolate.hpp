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
// The child: SIGINT/SIGTERM (and the crash signals) at their default actions and no signal
// blocked; killed (PR_SET_PDEATHSIG, SIGKILL) when the parent dies, and ends at once when the
// parent died before that was set; no core dump (RLIMIT_CORE 0 and not dumpable, which also
// holds where core_pattern pipes to a helper that ignores RLIMIT_CORE); its address space
// capped (RLIMIT_AS, IsolateOptions::max_child_memory_bytes above the parent's; not under
// AddressSanitizer, whose shadow memory needs terabytes of address space); its result file
// capped (RLIMIT_FSIZE, the result limit below). The death signal is sent when the thread that
// called run_isolated ends, which cannot happen while it waits here.
//
// `what` is the file the child reads, when it names one: a regular file at `what` ties the
// result limit to its size (IsolateOptions::result_bytes_per_input_byte x its size +
// result_floor_bytes, never above max_result_bytes).
//
// The parent's wait honours the stop flag (util/signals.hpp): on SIGINT/SIGTERM the child is
// killed and reaped at once and util::Interrupted is thrown (a stop requested before the call
// throws it without forking).
//
// Fork caveats: only the calling thread exists in the child, so call this before the process
// starts threads (thread pools, OpenCL) or while no other thread can hold a lock the function
// needs (the allocator, the logger); our executables load models and features at startup,
// before any thread. Calls from two threads run one after the other (a mutex: each child would
// otherwise inherit the other call's descriptors); the timeout counts from the start of the
// call's own turn. The child never runs atexit handlers or flushes stdio buffers it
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
  // The result limit: a larger result is refused. When `what` is a regular file, the limit is
  // result_bytes_per_input_byte x its size + result_floor_bytes (capped by max_result_bytes):
  // the HDF5 reader refuses a dataset that expands more than ~1100 times (util/h5.cpp), so a
  // model's or features file's content cannot legitimately be larger; the floor covers the
  // small fixed parts (each dataset's 64 KiB allowance, strings, the wire framing).
  size_t max_result_bytes = size_t(16) << 30;
  size_t result_bytes_per_input_byte = 1100;
  size_t result_floor_bytes = size_t(64) << 20;
  // The address space the child may add to the parent's (RLIMIT_AS); 0: twice the result
  // limit + 256 MiB (the decoded content, once in the reader's structures and once in
  // transit, plus libhdf5's caches). Not applied under AddressSanitizer.
  size_t max_child_memory_bytes = 0;
  size_t max_stderr_bytes = size_t(64) << 10;    // the child's stderr kept; the rest dropped
  std::string reader = "the reader";             // names the child in messages
  // When set, receives the child's captured stderr (the fuzz targets look for sanitizer
  // reports in it).
  std::string* child_stderr = nullptr;
  void Check() const;
};

// The result limit for a child that reads `what` (see IsolateOptions::max_result_bytes).
size_t isolated_result_limit(const std::string& what, const IsolateOptions& options);

// Whether this build caps the child's address space (false under AddressSanitizer).
bool isolate_caps_address_space();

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
