// Shared by the libFuzzer targets: the input bytes as a file (the loaders take paths), and the
// check of what a loader's child process reported.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

#include "util/isolate.hpp"

namespace wmscene::fuzz {

// Writes data to a per-process temporary file and returns its path (reused every input).
inline const std::string& write_input(const uint8_t* data, size_t size, const char* ext) {
  static std::string path;
  if (path.empty()) {
    const char* dir = std::getenv("TMPDIR");
    path = std::string(dir ? dir : "/tmp") + "/wmscene-fuzz-" + std::to_string(getpid()) + ext;
  }
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// Options for the isolated loaders under the fuzzer: the child is killed before libFuzzer's own
// -timeout (10 s in scripts/fuzz; a seed loads in well under 0.1 s, but a child's sanitizer
// report takes a second or more to symbolize on a loaded machine), and its stderr comes back
// to be checked.
inline util::IsolateOptions isolate_options(std::string* child_stderr) {
  util::IsolateOptions o;
  o.timeout_s = 5;
  o.child_stderr = child_stderr;
  return o;
}

// The isolated loaders turn any death of the child into an InputError: that is the
// containment of libhdf5's own bugs. A sanitizer report from the child that does not blame
// libhdf5 is a bug of ours in the child's code (the h5 layer, the reading code), so it fails
// the run here (abort: libFuzzer keeps the input). Blamed: the first stack frame outside the
// sanitizer / libFuzzer runtime, the allocator and libc's string functions (libhdf5's frames
// may have no function name: the module decides).
// timed_out: the child was killed at the deadline, so a report without a stack (cut while it
// was being written) says nothing either way.
inline void check_child_report(const std::string& err, bool timed_out) {
  const bool ubsan = err.find("runtime error:") != std::string::npos;
  // ASan's reports, and libFuzzer's malloc limit in the child ("== ERROR: libFuzzer:
  // out-of-memory (malloc(N))": a huge allocation, whose stack says who asked).
  if (!ubsan && err.find("==ERROR: ") == std::string::npos && err.find("ERROR: libFuzzer: out-of-memory") == std::string::npos)
    return;
  if (!ubsan && timed_out && err.find("    #0 ") == std::string::npos) return;
  bool hdf5 = false;
  if (!ubsan) {  // UBSan never fires inside libhdf5 (not instrumented)
    std::istringstream in(err);
    std::string line;
    while (std::getline(in, line)) {
      const size_t hash = line.find_first_not_of(' ');
      if (hash == std::string::npos || line[hash] != '#') continue;  // not a stack frame
      if (line.find("libhdf5") != std::string::npos) {
        hdf5 = true;
        break;
      }
      const size_t at = line.find(" in ");
      const std::string fn = at == std::string::npos ? std::string() : line.substr(at + 4);
      auto starts = [&](const char* p) { return fn.rfind(p, 0) == 0; };
      const bool runtime = starts("__asan") || starts("__interceptor") || starts("__sanitizer") ||
                           starts("__lsan") || starts("__ubsan") || starts("fuzzer::") || starts("malloc") ||
                           starts("calloc") || starts("realloc") || starts("free") || starts("operator new") ||
                           starts("operator delete") || starts("mem") || starts("str") || starts("__mem") ||
                           starts("__str") || line.find("sysdeps/") != std::string::npos ||
                           line.find("libc.so") != std::string::npos;
      if (!runtime) break;  // the first frame of our code (or of another library)
    }
  }
  if (hdf5) return;
  std::fprintf(stderr, "fuzz: the reader's child process reported a bug outside libhdf5:\n%s\n", err.c_str());
  std::abort();
}

// How the isolated loader's InputErrors ended, counted over a run and printed at exit (the
// run's record of what the isolation contained).
struct Outcomes {
  size_t loaded = 0, refused = 0, crashed = 0, timed_out = 0;
  ~Outcomes() {
    std::fprintf(stderr, "fuzz: outcomes: %zu loaded, %zu refused by a check, %zu crashed the reader (contained), %zu timed out (contained)\n",
                 loaded, refused, crashed, timed_out);
  }
  // Returns whether the reader timed out.
  bool count(const char* what) {
    const std::string w = what;
    if (w.find("crashed on this file") != std::string::npos || w.find("ended without finishing") != std::string::npos)
      ++crashed;
    else if (w.find("timed out after") != std::string::npos)
      return ++timed_out, true;
    else
      ++refused;
    return false;
  }
};
inline Outcomes& outcomes() {
  static Outcomes o;
  return o;
}

}  // namespace wmscene::fuzz
