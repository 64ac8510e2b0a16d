// Files written whole or not at all.
#pragma once
#include <string>

namespace wmscene::util {

// Write to temp_path(), then commit() renames it onto the target; if destroyed without
// commit() the temporary file is removed, so a failed write never leaves a half file and the
// previous file at that path stays as it was.
class AtomicFile {
 public:
  explicit AtomicFile(std::string target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  const std::string& temp_path() const { return temp_; }
  void commit();

 private:
  std::string target_, temp_;
  bool committed_ = false;
};

// Creates a directory and its parents; Error naming the path on failure.
void make_dirs(const std::string& dir);

// SHA-256-free content fingerprint (FNV-1a 64 of the bytes) as 16 hex digits; empty string
// when the file cannot be read.
std::string file_fingerprint(const std::string& path);

}  // namespace wmscene::util
