// util::run_isolated (a function run in a forked child) and the util::wire reader: every way a
// child can fail ends in the right exception in the parent, with no child process and no file
// descriptor left behind.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <string>
#include <type_traits>

#include "util/error.hpp"
#include "util/isolate.hpp"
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
  // A child that closes its pipes and then hangs is killed at the deadline too.
  sw.restart();
  EXPECT_HAS(input_error([]() -> std::string {
               for (int fd = 3; fd < 1024; ++fd) close(fd);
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
