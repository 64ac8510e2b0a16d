// Shared by the libFuzzer targets: the input bytes as a file (the loaders take paths).
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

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

}  // namespace wmscene::fuzz
