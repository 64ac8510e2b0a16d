#include "util/isolate.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/mman.h>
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
#include <sstream>
#include <thread>

#include "util/error.hpp"
#include "util/log.hpp"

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
  // *killed is set when the deadline passed.
  int reap(Clock::time_point deadline, bool* killed) {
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

[[noreturn]] void child_main(int result_fd, int stderr_fd, size_t max_result,
                             const std::function<void(const ResultSink&)>& fn) {
  ::dup2(stderr_fd, STDERR_FILENO);
  ::close(stderr_fd);
  const int null = ::open("/dev/null", O_RDWR);
  if (null >= 0) {
    ::dup2(null, STDIN_FILENO);
    ::dup2(null, STDOUT_FILENO);
    if (null > STDERR_FILENO) ::close(null);
  }
  // A crash handler inherited from the parent (a fuzzer's) must not run here either: the child
  // dies as it would with none, and the parent reports how.
  for (int sig : {SIGABRT, SIGFPE, SIGILL, SIGPIPE, SIGXFSZ}) ::signal(sig, SIG_DFL);
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  // The result file cannot grow past the limit (SIGXFSZ kills the child instead): a runaway
  // child cannot fill memory through it.
  const rlim_t cap = max_result > RLIM_INFINITY - kHeader - 1 ? RLIM_INFINITY : rlim_t(max_result + kHeader);
  const rlimit fsize{cap, cap};
  ::setrlimit(RLIMIT_FSIZE, &fsize);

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
    child_main(result.get(), err_w.get(), o.max_result_bytes, fn);
  }
  Child child(pid);
  err_w.reset();

  // Wait for the child to end (its stderr reaches end of file), keeping the start of stderr.
  std::string err;
  bool timed_out = false;
  char buf[1 << 14];
  while (err_r.get() >= 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{err_r.get(), POLLIN, 0};
    const int r = ::poll(&pfd, 1, static_cast<int>(std::min<long long>(left, 1000)));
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
  if (timed_out) child.kill();
  bool killed_late = false;
  // A child that closed its stderr early still has until the deadline (and 1 s at least).
  const int status = child.reap(timed_out ? Clock::now() : std::max(deadline, Clock::now() + std::chrono::seconds(1)), &killed_late);
  err_r.reset();

  if (o.child_stderr != nullptr) *o.child_stderr = err;
  const std::string said = first_line(err);
  if (!said.empty()) log().debug("{}: {} wrote to stderr: {}", what, o.reader, said);

  const std::string hostile = "; the file is corrupt or hostile";
  const std::string too_large = what + ": " + o.reader + "'s result is larger than the limit of " +
                                std::to_string(o.max_result_bytes) + " bytes";
  if (timed_out || killed_late)
    throw InputError(what + ": " + o.reader + " timed out after " + seconds_text(o.timeout_s) + " s" + hostile);
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGXFSZ) throw InputError(too_large);
    const char* name = ::strsignal(sig);
    throw InputError(what + ": " + o.reader + " crashed on this file: signal " + std::to_string(sig) +
                     " (" + (name ? name : "?") + ")" + hostile);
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
  if (size - kHeader > o.max_result_bytes) throw InputError(too_large);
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
