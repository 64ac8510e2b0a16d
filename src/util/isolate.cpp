#include "util/isolate.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cctype>
#include <cstring>
#include <limits>
#include <mutex>
#include <new>
#include <sstream>
#include <thread>

#include "util/error.hpp"
#include "util/log.hpp"
#include "util/signals.hpp"

// Sanitizers reserve terabytes of address space for their shadow memory: RLIMIT_AS would stop
// them at their start, so the child's address space is not capped in such a build.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define WMSCENE_ISOLATE_NO_AS_CAP 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define WMSCENE_ISOLATE_NO_AS_CAP 1
#endif
#endif

// Present when the process runs under a sanitizer: the death callback a fuzzer installs (it
// writes the current input as a crash artifact) must not run in the child, whose death the
// parent reports itself.
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace wmscene::util {

namespace {

using Clock = std::chrono::steady_clock;

// The child's result in the shared-memory file: one status byte, 7 zero bytes, the payload
// length (uint64, native), the payload (so it starts 8-byte aligned in the mapping).
constexpr size_t kHeader = 16;
constexpr char kResult = 'R', kInputError = 'I', kError = 'E', kOther = 'X';

class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { reset(); }
  int get() const { return fd_; }
  void reset() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_;
};

// Kills (SIGKILL) and reaps the child unless it was reaped already: no zombie on any path.
class Child {
 public:
  explicit Child(pid_t pid) : pid_(pid) {}
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      wait_blocking();
    }
  }
  void kill() { if (pid_ > 0) ::kill(pid_, SIGKILL); }
  // The wait status once the child has ended; waits at most until deadline, then kills it.
  // *killed is set when the deadline passed, *stopped when a stop was requested (SIGINT /
  // SIGTERM, util/signals.hpp): the child is then killed at once.
  int reap(Clock::time_point deadline, bool* killed, bool* stopped) {
    auto pause = std::chrono::microseconds(50);
    for (;;) {
      int st = 0;
      const pid_t r = ::waitpid(pid_, &st, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        return st;
      }
      if (r < 0 && errno != EINTR) {
        pid_ = -1;
        throw Error(std::string("waitpid: ") + std::strerror(errno));
      }
      if (stop_requested()) {
        *stopped = true;
        kill();
        return wait_blocking();
      }
      if (Clock::now() >= deadline) {
        *killed = true;
        kill();
        return wait_blocking();
      }
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(10000));
    }
  }

 private:
  int wait_blocking() {
    int st = 0;
    while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
    return st;
  }
  pid_t pid_;
};

void write_all(int fd, const char* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      _exit(120);  // the parent is gone or closed the pipe: nothing left to tell it
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
}

// The child's address space now (VmSize, /proc/self/statm), 0 when it cannot be read. Read
// with plain system calls, before anything in the child allocates.
size_t address_space_bytes() {
  const int fd = ::open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  char buf[64] = {};
  const ssize_t n = ::read(fd, buf, sizeof buf - 1);
  ::close(fd);
  if (n <= 0) return 0;
  size_t pages = 0;
  for (ssize_t i = 0; i < n && buf[i] >= '0' && buf[i] <= '9'; ++i) pages = pages * 10 + static_cast<size_t>(buf[i] - '0');
  return pages * static_cast<size_t>(::sysconf(_SC_PAGESIZE));
}

void set_limit(int resource, rlim_t cap) {
  rlimit cur{};
  if (::getrlimit(resource, &cur) == 0 && cur.rlim_max != RLIM_INFINITY && cur.rlim_max < cap) cap = cur.rlim_max;
  const rlimit lim{cap, cap};
  ::setrlimit(resource, &lim);
}

struct ChildSetup {
  pid_t parent = 0;
  size_t max_result = 0;  // the result limit (bytes of payload)
  size_t memory = 0;      // the address space the child may add (0: none, not capped)
  std::string what, reader;
};

[[noreturn]] void child_main(int result_fd, int stderr_fd, const ChildSetup& setup,
                             const std::function<void(const ResultSink&)>& fn) {
  // Die with the parent (SIGKILL when it ends), and end now if it is already gone (then the
  // death signal was set too late to fire: this child was adopted by another process).
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != setup.parent) _exit(123);
  ::dup2(stderr_fd, STDERR_FILENO);
  ::close(stderr_fd);
  const int null = ::open("/dev/null", O_RDWR);
  if (null >= 0) {
    ::dup2(null, STDIN_FILENO);
    ::dup2(null, STDOUT_FILENO);
    if (null > STDERR_FILENO) ::close(null);
  }
  // The parent's stop handlers must not run here: a SIGINT or SIGTERM (Ctrl-C reaches the
  // whole process group) ends the child, unless the parent ignores it (then so does the
  // child, as a process started with nohup would). A crash handler inherited from the parent (a
  // fuzzer's) must not run either: the child dies as it would with none, and the parent
  // reports how (SIGSEGV stays with a sanitizer, whose report the fuzz targets judge). No
  // signal stays blocked.
  for (int sig : {SIGINT, SIGTERM}) {
    struct sigaction now {};
    if (::sigaction(sig, nullptr, &now) == 0 && !(now.sa_flags & SA_SIGINFO) && now.sa_handler == SIG_IGN) continue;
    ::signal(sig, SIG_DFL);
  }
  for (int sig : {SIGABRT, SIGFPE, SIGILL, SIGPIPE, SIGXFSZ}) ::signal(sig, SIG_DFL);
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  // No core dump of a crash on a hostile file: RLIMIT_CORE 0, and not dumpable, which holds
  // also where core_pattern pipes to a helper (the kernel ignores RLIMIT_CORE there).
  set_limit(RLIMIT_CORE, 0);
  ::prctl(PR_SET_DUMPABLE, 0);
  // A runaway reader gets std::bad_alloc (reported below) instead of taking the machine's
  // memory.
  if (setup.memory > 0) {
    const size_t now = address_space_bytes();
    if (now > 0 && now <= std::numeric_limits<size_t>::max() - setup.memory) set_limit(RLIMIT_AS, rlim_t(now + setup.memory));
  }
  // The result file cannot grow past the limit (SIGXFSZ kills the child instead): a runaway
  // child cannot fill memory through it.
  const size_t max_result = setup.max_result;
  set_limit(RLIMIT_FSIZE, max_result > RLIM_INFINITY - kHeader - 1 ? RLIM_INFINITY : rlim_t(max_result + kHeader));

  char header[kHeader] = {};
  write_all(result_fd, header, kHeader);  // filled in at the end
  uint64_t len = 0;
  const ResultSink sink = [&](const char* p, size_t n) {
    write_all(result_fd, p, n);
    len += n;
  };
  char status = kResult;
  std::string message;
  try {
    fn(sink);
  } catch (const InputError& e) {
    status = kInputError;
    message = e.what();
  } catch (const Error& e) {
    status = kError;
    message = e.what();
  } catch (const std::bad_alloc&) {
    status = kInputError;
    message = setup.what + ": " + setup.reader + " ran out of memory" +
              (setup.memory > 0 ? " (its limit: " + std::to_string(setup.memory) + " bytes above the parent's)" : std::string()) +
              "; the file is corrupt or hostile";
  } catch (const std::exception& e) {
    status = kOther;
    message = e.what();
  } catch (...) {
    status = kOther;
    message = "an exception that is not a std::exception";
  }
  if (status != kResult) {  // the message replaces whatever was written
    if (::ftruncate(result_fd, kHeader) != 0 || ::lseek(result_fd, kHeader, SEEK_SET) < 0) _exit(121);
    write_all(result_fd, message.data(), message.size());
    len = message.size();
  }
  header[0] = status;
  std::memcpy(header + 8, &len, sizeof len);
  if (::pwrite(result_fd, header, kHeader, 0) != static_cast<ssize_t>(kHeader)) _exit(122);
  // Never exit(): no atexit handlers (HDF5's library close, the leak checker), no flush of
  // stdio buffers copied from the parent.
  _exit(0);
}

std::string stop_name(int sig) {
  if (sig == SIGINT) return "SIGINT";
  if (sig == SIGTERM) return "SIGTERM";
  return "signal " + std::to_string(sig);
}

// A message from the child as one printable line of bounded length.
std::string one_line(const std::string& s, size_t max_len = 2000) {
  std::string out = s.substr(0, max_len);
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
  if (s.size() > max_len) out += "...";
  return out;
}

// The first line of the child's stderr that says something (sanitizer reports start with a
// rule of '=' characters).
std::string first_line(const std::string& err) {
  std::istringstream in(err);
  std::string line;
  while (std::getline(in, line))
    if (std::any_of(line.begin(), line.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)); }))
      return one_line(line, 300);
  return {};
}

std::string seconds_text(double s) {
  std::ostringstream o;
  o << s;
  return o.str();
}

}  // namespace

void IsolateOptions::Check() const {
  require(std::isfinite(timeout_s) && timeout_s > 0, "isolate timeout_s", "must be > 0");
  require(max_result_bytes > 0, "isolate max_result_bytes", "must be > 0");
}

size_t isolated_result_limit(const std::string& what, const IsolateOptions& o) {
  struct stat st {};
  if (::stat(what.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return o.max_result_bytes;
  const size_t size = static_cast<size_t>(st.st_size);
  if (o.result_bytes_per_input_byte > 0 && size > (o.max_result_bytes / o.result_bytes_per_input_byte)) return o.max_result_bytes;
  const size_t tied = size * o.result_bytes_per_input_byte;
  if (tied > o.max_result_bytes - std::min(o.max_result_bytes, o.result_floor_bytes)) return o.max_result_bytes;
  return tied + o.result_floor_bytes;
}

bool isolate_caps_address_space() {
#ifdef WMSCENE_ISOLATE_NO_AS_CAP
  return false;
#else
  return true;
#endif
}

IsolatedResult::IsolatedResult(IsolatedResult&& o) noexcept { *this = std::move(o); }
IsolatedResult& IsolatedResult::operator=(IsolatedResult&& o) noexcept {
  if (this != &o) {
    if (map_ != nullptr) ::munmap(map_, map_len_);
    map_ = o.map_;
    map_len_ = o.map_len_;
    data_ = o.data_;
    size_ = o.size_;
    o.map_ = nullptr;
    o.map_len_ = o.size_ = 0;
    o.data_ = nullptr;
  }
  return *this;
}
IsolatedResult::~IsolatedResult() {
  if (map_ != nullptr) ::munmap(map_, map_len_);
}

IsolatedResult run_isolated(const std::string& what, const std::function<std::string()>& fn,
                            const IsolateOptions& options) {
  return run_isolated_stream(what, [&](const ResultSink& out) {
    const std::string bytes = fn();
    out(bytes.data(), bytes.size());
  }, options);
}

IsolatedResult run_isolated_stream(const std::string& what, const std::function<void(const ResultSink&)>& fn,
                                   const IsolateOptions& o) {
  o.Check();
  // One call at a time: a child forked while another call runs would hold that call's pipe
  // and result file open (its parent would then wait for both children).
  static std::mutex one_at_a_time;
  const std::lock_guard<std::mutex> lock(one_at_a_time);
  const auto interrupted = [&](int sig) {
    return Interrupted(what + ": stopped by " + stop_name(sig) + " while " + o.reader + " was reading it", sig);
  };
  if (const int sig = stop_signal()) throw interrupted(sig);

  ChildSetup setup;
  setup.parent = ::getpid();
  setup.max_result = isolated_result_limit(what, o);
  setup.what = what;
  setup.reader = o.reader;
  if (isolate_caps_address_space()) {
    const size_t m = setup.max_result;
    setup.memory = o.max_child_memory_bytes > 0 ? o.max_child_memory_bytes
                   : m > (std::numeric_limits<size_t>::max() - (size_t(256) << 20)) / 2 ? std::numeric_limits<size_t>::max() / 2
                                                                                       : 2 * m + (size_t(256) << 20);
  }
  Fd result(::memfd_create("wmscene-isolated-result", MFD_CLOEXEC));
  if (result.get() < 0) throw Error(what + ": cannot create the result file: " + std::strerror(errno));
  int ep[2];
  if (::pipe2(ep, O_CLOEXEC) != 0) throw Error(what + ": cannot create a pipe: " + std::strerror(errno));
  Fd err_r(ep[0]), err_w(ep[1]);

  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.timeout_s));
  const pid_t pid = ::fork();
  if (pid < 0) throw Error(what + ": cannot fork the reader process: " + std::strerror(errno));
  if (pid == 0) {
    ::close(err_r.get());
    child_main(result.get(), err_w.get(), setup, fn);
  }
  Child child(pid);
  err_w.reset();

  // Wait for the child to end (its stderr reaches end of file), keeping the start of stderr.
  // A stop request (SIGINT interrupts the poll; a flag set otherwise is seen within 25 ms)
  // kills the child at once.
  std::string err;
  bool timed_out = false, stopped = false;
  char buf[1 << 14];
  while (err_r.get() >= 0) {
    if (stop_requested()) {
      stopped = true;
      break;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{err_r.get(), POLLIN, 0};
    const int r = ::poll(&pfd, 1, static_cast<int>(std::min<long long>(left, 25)));
    if (r < 0) {
      if (errno == EINTR) continue;
      throw Error(what + ": poll: " + std::strerror(errno));
    }
    if (r == 0) continue;
    const ssize_t got = ::read(err_r.get(), buf, sizeof buf);
    if (got < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (got <= 0) {
      err_r.reset();
      break;
    }
    if (err.size() < o.max_stderr_bytes)
      err.append(buf, std::min(static_cast<size_t>(got), o.max_stderr_bytes - err.size()));
  }
  if (timed_out || stopped) child.kill();
  bool killed_late = false, stopped_late = false;
  // A child that closed its stderr early still has until the deadline (and 1 s at least).
  const int status = child.reap(timed_out || stopped ? Clock::now() : std::max(deadline, Clock::now() + std::chrono::seconds(1)),
                                &killed_late, &stopped_late);
  err_r.reset();
  // A stop wins over whatever the child did: Ctrl-C reaches the child too, which then dies of
  // SIGINT, and that is no crash on the file.
  const bool died_of_stop = WIFSIGNALED(status) && (WTERMSIG(status) == SIGINT || WTERMSIG(status) == SIGTERM);
  if (const int sig = stop_signal(); sig != 0 && (stopped || stopped_late || died_of_stop)) throw interrupted(sig);

  if (o.child_stderr != nullptr) *o.child_stderr = err;
  const std::string said = first_line(err);
  if (!said.empty()) log().debug("{}: {} wrote to stderr: {}", what, o.reader, said);

  const std::string hostile = "; the file is corrupt or hostile";
  std::string too_large = what + ": " + o.reader + "'s result is larger than the limit of " +
                          std::to_string(setup.max_result) + " bytes";
  if (setup.max_result != o.max_result_bytes) {
    struct stat in {};
    if (::stat(what.c_str(), &in) == 0)
      too_large += " (" + std::to_string(o.result_bytes_per_input_byte) + " x the file's " + std::to_string(in.st_size) +
                   " bytes + " + std::to_string(o.result_floor_bytes) + ")";
  }
  if (timed_out || killed_late)
    throw InputError(what + ": " + o.reader + " timed out after " + seconds_text(o.timeout_s) + " s" + hostile);
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGXFSZ) throw InputError(too_large);
    const char* name = ::strsignal(sig);
    throw InputError(what + ": " + o.reader + " crashed on this file: signal " + std::to_string(sig) +
                     " (" + (name ? name : "?") + (WCOREDUMP(status) ? ", core dumped" : "") + ")" + hostile);
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw InputError(what + ": " + o.reader + " crashed on this file: exit status " +
                     std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + hostile);

  struct stat st {};
  if (::fstat(result.get(), &st) != 0) throw Error(what + ": fstat of the result file: " + std::strerror(errno));
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size < kHeader)
    throw InputError(what + ": " + o.reader + "'s result is truncated (" + std::to_string(size) + " of at least " +
                     std::to_string(kHeader) + " bytes)" + hostile);
  if (size - kHeader > setup.max_result) throw InputError(too_large);
  IsolatedResult out;
  out.map_ = ::mmap(nullptr, static_cast<size_t>(size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, result.get(), 0);
  if (out.map_ == MAP_FAILED) {
    out.map_ = nullptr;
    throw Error(what + ": cannot map the result (" + std::to_string(size) + " bytes): " + std::strerror(errno));
  }
  out.map_len_ = static_cast<size_t>(size);
  result.reset();
  const char* base = static_cast<const char*>(out.map_);
  if (base[0] == 0) throw InputError(what + ": " + o.reader + " ended without finishing its result" + hostile);
  uint64_t declared = 0;
  std::memcpy(&declared, base + 8, sizeof declared);
  if (declared != size - kHeader)
    throw InputError(what + ": " + o.reader + "'s result is " + (declared > size - kHeader ? "truncated" : "longer than declared") +
                     " (" + std::to_string(size - kHeader) + " bytes, " + std::to_string(declared) + " declared)" + hostile);
  out.data_ = base + kHeader;
  out.size_ = static_cast<size_t>(declared);
  switch (base[0]) {
    case kResult:
      return out;
    case kInputError:
      throw InputError(one_line(std::string(out.bytes())));
    case kError:
      throw Error(one_line(std::string(out.bytes())));
    case kOther:
      throw InputError(what + ": " + o.reader + " failed: " + one_line(std::string(out.bytes())));
    default:
      throw InputError(what + ": " + o.reader + "'s result has an unknown status byte" + hostile);
  }
}

}  // namespace wmscene::util
