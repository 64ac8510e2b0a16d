// util::run_isolated (a function run in a forked child) and the util::wire reader: every way a
// child can fail ends in the right exception in the parent, with no child process and no file
// descriptor left behind; the child's limits (core, address space, result size tied to the
// file, death with the parent), the stop flag during the wait, two callers at once, and a FIFO
// given to the HDF5 reader.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/isolate.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"
#include "util/wire.hpp"

using namespace wmscene;

namespace {

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

size_t open_fds() {
  size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) n += e.path().empty() ? 0 : 1;
  return n;
}

// The InputError message of run_isolated(fn); a failure when it returns or throws otherwise.
template <class F>
std::string input_error(F&& fn, util::IsolateOptions o = {}) {
  try {
    if constexpr (std::is_invocable_v<F, const util::ResultSink&>)
      util::run_isolated_stream("thing.h5", fn, o);
    else
      util::run_isolated("thing.h5", fn, o);
  } catch (const util::InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "no error";
  return "";
}

class IsolateTest : public ::testing::Test {
 protected:
  void SetUp() override { fds_ = open_fds(); }
  void TearDown() override {
    // No zombie and no child left: this process has no children at all.
    errno = 0;
    EXPECT_EQ(waitpid(-1, nullptr, WNOHANG), -1);
    EXPECT_EQ(errno, ECHILD);
    EXPECT_EQ(open_fds(), fds_) << "a file descriptor was left open";
  }
  size_t fds_ = 0;
};

TEST_F(IsolateTest, ReturnsTheChildsBytes) {
  EXPECT_EQ(util::run_isolated("x", [] { return std::string("hello\0world", 11); }).str(), std::string("hello\0world", 11));
  EXPECT_EQ(util::run_isolated("x", [] { return std::string(); }).str(), "");
  // Larger than a pipe's buffer many times over, every byte kept.
  std::string big(40u << 20, '\0');
  for (size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 2654435761u >> 13);
  const util::IsolatedResult r = util::run_isolated("x", [&] { return big; });
  EXPECT_TRUE(r.bytes() == big);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(r.bytes().data()) % 8, 0u);
}

TEST_F(IsolateTest, AStreamedResultArrivesWholeAndAnErrorDropsIt) {
  const util::IsolatedResult r = util::run_isolated_stream("x", [](const util::ResultSink& out) {
    out("abc", 3);
    const std::string block(3 << 20, 'q');
    out(block.data(), block.size());
    out("xyz", 3);
  });
  ASSERT_EQ(r.bytes().size(), 6u + (3u << 20));
  EXPECT_EQ(r.bytes().substr(0, 4), "abcq");
  EXPECT_EQ(r.bytes().substr(r.bytes().size() - 4), "qxyz");
  try {
    util::run_isolated_stream("x", [](const util::ResultSink& out) {
      out("half a result", 13);
      throw util::InputError("thing.h5: bad field");
    });
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    EXPECT_STREQ(e.what(), "thing.h5: bad field");
  }
}

TEST_F(IsolateTest, TheChildRunsInAnotherProcess) {
  const pid_t parent = getpid();
  const std::string child = util::run_isolated("x", [] { return std::to_string(getpid()); }).str();
  EXPECT_NE(child, std::to_string(parent));
  int touched = 0;
  util::run_isolated("x", [&] {
    touched = 1;  // the child's copy
    return std::string();
  });
  EXPECT_EQ(touched, 0);
}

TEST_F(IsolateTest, ExceptionsComeBackWithTheirKind) {
  try {
    util::run_isolated("x", []() -> std::string { throw util::InputError("thing.h5:/tree: bad index"); });
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    EXPECT_STREQ(e.what(), "thing.h5:/tree: bad index");
  }
  try {
    util::run_isolated("x", []() -> std::string { throw util::Error("disk on fire"); });
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    ADD_FAILURE() << "an Error became an InputError: " << e.what();
  } catch (const util::Error& e) {
    EXPECT_STREQ(e.what(), "disk on fire");
  }
  EXPECT_HAS(input_error([]() -> std::string { throw std::runtime_error("odd"); }), "thing.h5: the reader failed: odd");
  // The message of a taken-over child is one line of bounded length.
  const std::string e = input_error([]() -> std::string { throw util::InputError(std::string(100000, 'a') + "\nsecond"); });
  EXPECT_EQ(e.find('\n'), std::string::npos);
  EXPECT_LT(e.size(), 2100u);
}

TEST_F(IsolateTest, ACrashIsAnInputErrorNamingTheFileAndSignal) {
  const std::string e = input_error([]() -> std::string { std::abort(); });
  EXPECT_HAS(e, "thing.h5: the reader crashed on this file: signal 6");
  EXPECT_HAS(e, "corrupt or hostile");
  EXPECT_HAS(input_error([]() -> std::string {
               ::kill(getpid(), SIGKILL);
               return "";
             }),
             "signal 9");
  EXPECT_HAS(input_error([]() -> std::string { _exit(3); }), "exit status 3");
  util::IsolateOptions o;
  o.reader = "the HDF5 reader";
  EXPECT_HAS(input_error([]() -> std::string { std::abort(); }, o), "the HDF5 reader crashed");
}

TEST_F(IsolateTest, AHangIsKilledAtTheDeadline) {
  util::IsolateOptions o;
  o.timeout_s = 0.5;
  util::Stopwatch sw;
  EXPECT_HAS(input_error([]() -> std::string {
               for (;;) pause();
             }, o),
             "thing.h5: the reader timed out after 0.5 s");
  EXPECT_LT(sw.seconds(), 3.0);
  // A child that closes its pipes (its stderr, fd 2, included: the parent then sees the end of
  // its stderr early) and then hangs is killed at the deadline too.
  sw.restart();
  EXPECT_HAS(input_error([]() -> std::string {
               for (int fd = 2; fd < 1024; ++fd) close(fd);
               for (;;) pause();
             }, o),
             "timed out");
  EXPECT_LT(sw.seconds(), 3.0);
}

TEST_F(IsolateTest, AMissingTruncatedOrOversizedResultIsRefused) {
  EXPECT_HAS(input_error([]() -> std::string { _exit(0); }), "thing.h5: the reader ended without finishing its result");
  EXPECT_HAS(input_error([](const util::ResultSink& out) {
               out("partial", 7);
               _exit(0);
             }),
             "ended without finishing its result");
  util::IsolateOptions o;
  o.max_result_bytes = 1000;
  EXPECT_HAS(input_error([] { return std::string(5000, 'x'); }, o), "result is larger than the limit of 1000 bytes");
  EXPECT_EQ(util::run_isolated("x", [] { return std::string(1000, 'x'); }, o).bytes().size(), 1000u);
}

TEST_F(IsolateTest, TheChildsStderrIsCapturedAndBounded) {
  std::string err;
  util::IsolateOptions o;
  o.child_stderr = &err;
  const std::string r = util::run_isolated("x", [] {
    std::fputs("first line of the child\n", stderr);
    const std::string spam(1 << 16, 'z');
    for (int i = 0; i < 64; ++i) std::fputs(spam.c_str(), stderr);  // 4 MiB
    return std::string("done");
  }, o).str();
  EXPECT_EQ(r, "done");
  EXPECT_EQ(err.rfind("first line of the child\n", 0), 0u) << err.substr(0, 100);
  EXPECT_EQ(err.size(), o.max_stderr_bytes);
}

TEST_F(IsolateTest, OptionsAreChecked) {
  util::IsolateOptions o;
  o.timeout_s = 0;
  EXPECT_THROW(util::run_isolated("x", [] { return std::string(); }, o), util::InputError);
}

// A fresh folder, removed afterwards.
struct TempDir {
  TempDir() {
    std::string t = (std::filesystem::temp_directory_path() / "wmscene-isolate-XXXXXX").string();
    if (::mkdtemp(t.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path = t;
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::string file(const std::string& name, size_t bytes) const {
    const std::string p = path + "/" + name;
    std::ofstream(p, std::ios::binary) << std::string(bytes, 'h');
    return p;
  }
  size_t entries() const {
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(path)) n += e.path().empty() ? 0 : 1;
    return n;
  }
  std::string path;
};

// The stop handlers for one test: SIGINT/SIGTERM set the flag; afterwards the flag is cleared
// and both signals are back at their defaults.
struct StopHandlers {
  StopHandlers() { util::install_stop_handlers(); }
  ~StopHandlers() {
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    util::clear_stop();
  }
};

std::string hang() {
  for (;;) pause();
}

TEST_F(IsolateTest, AStopRequestKillsAHungChildAtOnce) {
  const StopHandlers handlers;
  util::IsolateOptions o;
  o.timeout_s = 60;
  // Ctrl-C (SIGINT) from another thread while the child hangs: the call ends at once, the
  // child killed and reaped (TearDown), an Interrupted that main() turns into exit 130.
  {
    std::thread ctrl_c([] {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      ::kill(::getpid(), SIGINT);
    });
    util::Stopwatch sw;
    try {
      util::run_isolated("thing.h5", hang, o);
      ADD_FAILURE() << "no error";
    } catch (const util::Interrupted& e) {
      EXPECT_EQ(e.signal(), SIGINT);
      EXPECT_EQ(util::exit_code_for(e), 130);
      EXPECT_HAS(e.what(), "thing.h5: stopped by SIGINT while the reader was reading it");
    }
    ctrl_c.join();
    EXPECT_LT(sw.seconds(), 3.0) << "the stop was not honoured (timeout 60 s)";
  }
  // SIGTERM to a child that has closed its stderr (the wait is then in the reaping loop).
  util::clear_stop();
  {
    std::thread term([] {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      ::kill(::getpid(), SIGTERM);
    });
    util::Stopwatch sw;
    try {
      util::run_isolated("thing.h5", []() -> std::string {
        for (int fd = 2; fd < 1024; ++fd) close(fd);
        return hang();
      }, o);
      ADD_FAILURE() << "no error";
    } catch (const util::Interrupted& e) {
      EXPECT_EQ(e.signal(), SIGTERM);
      EXPECT_EQ(util::exit_code_for(e), 143);
    }
    term.join();
    EXPECT_LT(sw.seconds(), 3.0);
  }
  // Ctrl-C reaches the whole process group, so the child dies of SIGINT too: that is the stop,
  // not a crash on the file.
  util::clear_stop();
  EXPECT_THROW(util::run_isolated("thing.h5", []() -> std::string {
    ::kill(::getppid(), SIGINT);
    ::kill(::getpid(), SIGINT);
    return hang();
  }, o), util::Interrupted);
  // A stop already requested: no child at all.
  const TempDir dir;
  const std::string marker = dir.path + "/ran";
  EXPECT_THROW(util::run_isolated("thing.h5", [&] {
    std::ofstream(marker) << "the child ran";
    return std::string();
  }, o), util::Interrupted);
  EXPECT_FALSE(std::filesystem::exists(marker));
}

TEST_F(IsolateTest, TheChildsSignalsAreAtTheirDefaults) {
  const StopHandlers handlers;
  // The parent's stop handler must not run in the child: a SIGINT there ends the child
  // (with the inherited handler it would set its copy of the flag and go on).
  EXPECT_HAS(input_error([]() -> std::string {
               ::kill(::getpid(), SIGINT);
               return "survived SIGINT";
             }),
             "signal 2");
  EXPECT_HAS(input_error([]() -> std::string {
               ::kill(::getpid(), SIGTERM);
               return "survived SIGTERM";
             }),
             "signal 15");
  EXPECT_EQ(util::stop_signal(), 0) << "the child's signal reached the parent's flag";
  // No signal blocked in the child, whatever the calling thread blocks.
  sigset_t block, old;
  sigemptyset(&block);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGUSR1);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &block, &old), 0);
  const std::string blocked = util::run_isolated("x", [] {
    sigset_t now;
    sigprocmask(SIG_SETMASK, nullptr, &now);
    return std::to_string(sigismember(&now, SIGTERM)) + std::to_string(sigismember(&now, SIGUSR1));
  }).str();
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  EXPECT_EQ(blocked, "00");
  // A parent that ignores SIGINT (started with nohup, or in the background by a script) has a
  // child that ignores it too.
  ::signal(SIGINT, SIG_IGN);
  EXPECT_EQ(util::run_isolated("x", []() -> std::string {
              ::kill(::getpid(), SIGINT);
              return "ignored";
            }).str(),
            "ignored");
}

TEST_F(IsolateTest, AKilledParentTakesItsChildAlong) {
  // This process adopts the orphans of its descendants (a subreaper), so it can see what
  // becomes of the reader child once the process that started it is killed.
  ASSERT_EQ(prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  int p[2];
  ASSERT_EQ(pipe(p), 0);
  const pid_t loader = fork();
  ASSERT_GE(loader, 0);
  if (loader == 0) {
    close(p[0]);
    util::IsolateOptions o;
    o.timeout_s = 60;
    try {
      util::run_isolated("x", [&]() -> std::string {
        const pid_t me = getpid();
        if (write(p[1], &me, sizeof me) != sizeof me) _exit(1);
        return hang();
      }, o);
    } catch (...) {
    }
    _exit(0);
  }
  close(p[1]);
  pid_t reader = 0;
  const bool got = read(p[0], &reader, sizeof reader) == static_cast<ssize_t>(sizeof reader);
  close(p[0]);
  kill(loader, SIGKILL);
  int st = 0;
  waitpid(loader, &st, 0);
  ASSERT_TRUE(got) << "the reader child did not start";
  // The reader must die with its parent (PR_SET_PDEATHSIG), not hang on for its 60 s.
  bool died = false;
  util::Stopwatch sw;
  while (sw.seconds() < 5) {
    const pid_t r = waitpid(reader, &st, WNOHANG);
    if (r == reader) {
      died = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!died) {
    kill(reader, SIGKILL);
    waitpid(reader, &st, 0);
  }
  prctl(PR_SET_CHILD_SUBREAPER, 0);
  EXPECT_TRUE(died) << "the reader child outlived its killed parent by 5 s";
  EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL) << "status " << st;
}

std::string core_pattern() {
  std::ifstream in("/proc/sys/kernel/core_pattern");
  std::string s;
  std::getline(in, s);
  return s;
}

TEST_F(IsolateTest, ACrashLeavesNoCoreDump) {
  // The child's own view: no core limit, not dumpable.
  EXPECT_EQ(util::run_isolated("x", [] {
              rlimit r{};
              getrlimit(RLIMIT_CORE, &r);
              return std::to_string(r.rlim_cur) + "/" + std::to_string(r.rlim_max) + " dumpable " +
                     std::to_string(prctl(PR_GET_DUMPABLE));
            }).str(),
            "0/0 dumpable 0");
  // A crash in a folder where the kernel would write a core file (core_pattern "core..."):
  // first a plain child that may dump (the control: it shows a core would be seen), then the
  // reader child, which even raises its core limit again (root may) before it aborts.
  const std::string pattern = core_pattern();
  const bool in_cwd = !pattern.empty() && pattern[0] != '|' && pattern.find('/') == std::string::npos;
  const bool sanitized = !util::isolate_caps_address_space();  // a sanitizer dumps no core of its own
  const TempDir control, reader;
  if (in_cwd && !sanitized) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const rlimit any{RLIM_INFINITY, RLIM_INFINITY};
      setrlimit(RLIMIT_CORE, &any);
      if (chdir(control.path.c_str()) != 0) _exit(1);
      std::abort();
    }
    int st = 0;
    waitpid(pid, &st, 0);
    if (WCOREDUMP(st))
      EXPECT_GT(control.entries(), 0u) << "a core was dumped, but not into the folder";
    else
      std::printf("[   NOTE   ] a plain child dumped no core here (no privilege to raise RLIMIT_CORE?): the folder check below proves little\n");
  } else {
    std::printf("[   NOTE   ] core_pattern '%s'%s: no control dump; the child's limits above are the proof\n", pattern.c_str(),
                sanitized ? " in a sanitizer build" : "");
  }
  const std::string e = input_error([&]() -> std::string {
    const rlimit any{RLIM_INFINITY, RLIM_INFINITY};
    setrlimit(RLIMIT_CORE, &any);
    if (chdir(reader.path.c_str()) != 0) _exit(1);
    std::abort();
  });
  EXPECT_HAS(e, "signal 6");
  EXPECT_EQ(e.find("core dumped"), std::string::npos) << e;
  EXPECT_EQ(reader.entries(), 0u) << "the reader child left a core file";
}

TEST_F(IsolateTest, TheChildsAddressSpaceIsCapped) {
  util::IsolateOptions o;
  o.max_child_memory_bytes = size_t(256) << 20;
  const std::string as = util::run_isolated("x", [] {
    rlimit r{};
    getrlimit(RLIMIT_AS, &r);
    return r.rlim_cur == RLIM_INFINITY ? std::string("unlimited") : std::to_string(r.rlim_cur);
  }, o).str();
  if (!util::isolate_caps_address_space()) {
    std::printf("[   NOTE   ] sanitizer build: the child's address space is not capped (RLIMIT_AS %s)\n", as.c_str());
    EXPECT_EQ(as, "unlimited");
    return;
  }
  ASSERT_NE(as, "unlimited");
  EXPECT_GT(std::stoull(as), o.max_child_memory_bytes);
  // 2 GiB more than allowed: std::bad_alloc in the child, reported as running out of memory.
  const auto grab = [](size_t bytes) {
    return [bytes]() -> std::string {
      std::vector<char> v(bytes);
      return std::to_string(v.size());
    };
  };
  EXPECT_HAS(input_error(grab(size_t(2) << 30), o),
             "thing.h5: the reader ran out of memory (its limit: 268435456 bytes above the parent's); the file is corrupt or hostile");
  EXPECT_EQ(util::run_isolated("x", grab(size_t(64) << 20), o).str(), std::to_string(size_t(64) << 20));
  // The default follows the result limit: a 1000-byte file allows 2 x (1100 x 1000 + 64 MiB)
  // + 256 MiB, about 390 MiB.
  const TempDir dir;
  const std::string small = dir.file("small.h5", 1000);
  try {
    util::run_isolated(small, grab(size_t(1) << 30));
    ADD_FAILURE() << "a 1 GiB allocation for a 1000-byte file was allowed";
  } catch (const util::InputError& e) {
    EXPECT_HAS(e.what(), "small.h5: the reader ran out of memory");
  }
  EXPECT_EQ(util::run_isolated(small, grab(size_t(128) << 20)).str(), std::to_string(size_t(128) << 20));
}

TEST_F(IsolateTest, TheResultLimitFollowsTheFilesSize) {
  const TempDir dir;
  const std::string model = dir.file("model.h5", 1000);
  util::IsolateOptions o;
  EXPECT_EQ(util::isolated_result_limit(model, o), 1100u * 1000u + (size_t(64) << 20));
  EXPECT_EQ(util::isolated_result_limit(dir.path + "/absent.h5", o), o.max_result_bytes);  // not a file: the ceiling
  EXPECT_EQ(util::isolated_result_limit(dir.path, o), o.max_result_bytes);
  o.result_bytes_per_input_byte = 3;
  o.result_floor_bytes = 100;
  EXPECT_EQ(util::isolated_result_limit(model, o), 3100u);
  EXPECT_EQ(util::run_isolated(model, [] { return std::string(3100, 'r'); }, o).bytes().size(), 3100u);
  try {
    util::run_isolated(model, [] { return std::string(3101, 'r'); }, o);
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    EXPECT_HAS(e.what(), "model.h5: the reader's result is larger than the limit of 3100 bytes (3 x the file's 1000 bytes + 100)");
  }
  // A streamed result past the limit is stopped while it is written (RLIMIT_FSIZE), not after.
  util::Stopwatch sw;
  try {
    util::run_isolated_stream(model, [](const util::ResultSink& out) {
      const std::string block(1 << 20, 'r');
      for (int i = 0; i < 1024; ++i) out(block.data(), block.size());  // 1 GiB
    }, o);
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    EXPECT_HAS(e.what(), "model.h5: the reader's result is larger than the limit of 3100 bytes");
  }
  EXPECT_LT(sw.seconds(), 2.0);
  // The ceiling still holds for a large file.
  o.max_result_bytes = 2000;
  EXPECT_EQ(util::isolated_result_limit(model, o), 2000u);
}

TEST_F(IsolateTest, TwoThreadsLoadingAtOnceBothSucceed) {
  // Two threads call the loader at the same time, 8 times each; every child sleeps 30 ms, says
  // something on stderr and returns its own payload. Every call succeeds with its own bytes and
  // its own stderr, and the children never overlap in time (one call at a time).
  //
  // Outside its calls a worker neither allocates nor starts or ends (the results are kept
  // mapped and read after both threads joined; both threads start and end together): a child
  // forked while the other thread is inside the allocator inherits the allocator's lock. glibc's
  // malloc resets its locks in the child, GCC 12's sanitizer allocator does not (LLVM added its
  // fork handlers in release 18), and the child then hung until the 30 s timeout in a CI run
  // under ASan. docs/reliability.md, "Fork caveats".
  struct Call {
    util::IsolatedResult result;
    std::string err, error;
  };
  std::vector<Call> calls(16);
  std::vector<std::string> tags;
  for (int t = 0; t < 2; ++t)
    for (int i = 0; i < 8; ++i) tags.push_back(std::to_string(t) + ":" + std::to_string(i));
  const auto now_ns = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  };
  std::atomic<int> started{0}, finished{0};
  const auto meet = [](std::atomic<int>& n) {
    n.fetch_add(1);
    while (n.load() < 2) std::this_thread::yield();
  };
  const auto worker = [&](int t) {
    meet(started);
    for (int i = 0; i < 8; ++i) {
      Call& c = calls[static_cast<size_t>(t * 8 + i)];
      const std::string& tag = tags[static_cast<size_t>(t * 8 + i)];
      util::IsolateOptions o;
      o.child_stderr = &c.err;
      try {
        c.result = util::run_isolated(tag, [&] {
          const long long start = now_ns();
          std::fprintf(stderr, "child %s\n", tag.c_str());
          std::this_thread::sleep_for(std::chrono::milliseconds(30));
          return tag + " " + std::to_string(start) + " " + std::to_string(now_ns()) + " " + std::string(100000, 'p');
        }, o);
      } catch (const std::exception& e) {
        c.error = e.what();
      }
    }
    meet(finished);
  };
  std::thread a(worker, 0), b(worker, 1);
  a.join();
  b.join();
  std::vector<std::pair<long long, long long>> spans;
  for (size_t k = 0; k < calls.size(); ++k) {
    const Call& c = calls[k];
    const std::string& tag = tags[k];
    EXPECT_EQ(c.error, "") << tag;
    EXPECT_EQ(c.err, "child " + tag + "\n") << tag;
    const std::string result = c.result.str();
    ASSERT_EQ(result.rfind(tag + " ", 0), 0u) << tag;
    std::istringstream in(result.substr(tag.size()));
    long long start = 0, end = 0;
    in >> start >> end;
    spans.emplace_back(start, end);
  }
  std::sort(spans.begin(), spans.end());
  for (size_t i = 1; i < spans.size(); ++i) EXPECT_LE(spans[i - 1].second, spans[i].first) << "two children ran at once";
}

TEST_F(IsolateTest, AFifoGivenToTheHdf5ReaderIsRefusedAtOnce) {
  // A named pipe as a model path would block open() until a writer appears (in the reader
  // child: until the timeout). The HDF5 open refuses it before opening.
  const TempDir dir;
  const std::string fifo = dir.path + "/model.h5";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  util::IsolateOptions o;
  o.timeout_s = 10;
  util::Stopwatch sw;
  const std::string e = input_error([&] {
    util::h5::open_file(fifo);
    return std::string();
  }, o);
  EXPECT_LT(sw.seconds(), 3.0);
  EXPECT_EQ(e, fifo + ": is a named pipe (FIFO), not a regular file");
  EXPECT_EQ(input_error([&] {
              util::h5::open_file(dir.path);
              return std::string();
            }),
            dir.path + ": is a folder, not a regular file");
}

// ---- util::wire ----

std::string sample() {
  util::wire::Writer w("sample");
  w(int32_t(-7));
  w(true);
  w(std::string("name"));
  w(std::vector<float>{1.5f, 2.5f});
  w(std::vector<std::string>{"a", "bc"});
  return w.take();
}

void read_sample(const std::string& bytes) {
  util::wire::Reader r(bytes, "sample", "sample.bin");
  int32_t i = 0;
  bool b = false;
  std::string s;
  std::vector<float> v;
  std::vector<std::string> names;
  r(i);
  r(b);
  r(s);
  r(v);
  r(names);
  r.finish();
  EXPECT_EQ(i, -7);
  EXPECT_TRUE(b);
  EXPECT_EQ(s, "name");
  EXPECT_EQ(v, (std::vector<float>{1.5f, 2.5f}));
  EXPECT_EQ(names, (std::vector<std::string>{"a", "bc"}));
}

TEST(WireTest, RoundTripAndEveryTruncationIsAnInputError) {
  const std::string bytes = sample();
  read_sample(bytes);
  for (size_t n = 0; n < bytes.size(); ++n) EXPECT_THROW(read_sample(bytes.substr(0, n)), util::InputError) << n;
  EXPECT_THROW(read_sample(bytes + "x"), util::InputError);  // left over
  util::wire::Writer other("other");
  EXPECT_THROW(read_sample(other.take()), util::InputError);  // another kind
}

TEST(WireTest, AHostileLengthIsRefusedBeforeAllocating) {
  util::wire::Writer w("sample");
  w(int32_t(1));
  w(true);
  w(uint64_t(1) << 60);  // a string "of 2^60 bytes"
  try {
    read_sample(w.take());
    ADD_FAILURE() << "no error";
  } catch (const util::InputError& e) {
    EXPECT_HAS(e.what(), "sample.bin: truncated: a string of 1152921504606846976 elements runs past the end");
  }
  util::wire::Writer f("sample");
  f(int32_t(1));
  f(uint8_t(2));  // a flag that is neither 0 nor 1
  EXPECT_THROW(read_sample(f.take()), util::InputError);
}

}  // namespace
