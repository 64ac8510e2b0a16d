// Files written whole or not at all, and durably.
#pragma once
#include <cstddef>
#include <string>
#include <string_view>

namespace wmscene::util {

// A file written beside its target and moved into place only when complete:
//
//   AtomicFile out(path);        // creates "<path>.tmp.<pid>.<random><suffix>", exclusively
//   out.write(bytes);            // every byte, or Error "<path>: cannot write ...: <reason>"
//   out.commit();                // fsync, close, rename onto <path>, fsync the folder
//
// The temporary file is created with O_CREAT | O_EXCL | O_NOFOLLOW under an unpredictable
// name, so neither a file nor a symlink planted in the folder can redirect the write. If the
// object is destroyed without commit() (an exception, a failed write, a full disk) the
// temporary file is removed, so the file that was at <path> before stays byte for byte as it
// was. Writers that must open the file by name themselves (a library that takes a path)
// may write through temp_path(); commit() then checks that the name still refers to the file
// created here before it renames it.
//
// Failures are util::Error (exit 1) naming the target, except a missing folder, which is bad
// usage (InputError, exit 2). A file-size limit (RLIMIT_FSIZE) is reported like a full disk
// ("File too large") instead of killing the process with SIGXFSZ.
class AtomicFile {
 public:
  // temp_suffix ends the temporary name (e.g. ".avi", for writers that choose the format by
  // the file name).
  explicit AtomicFile(std::string target, const std::string& temp_suffix = "");
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::string& target() const { return target_; }
  const std::string& temp_path() const { return temp_; }
  // The open descriptor of the temporary file (-1 after commit()).
  int fd() const { return fd_; }
  // Appends n bytes at the current offset; Error naming the target on any failure.
  void write(const void* data, size_t n);
  void write(std::string_view bytes) { write(bytes.data(), bytes.size()); }
  // fsync + close (both checked), rename onto the target, fsync the folder.
  void commit();
  bool committed() const { return committed_; }

 private:
  std::string target_, temp_;
  int fd_ = -1;
  unsigned long long dev_ = 0, ino_ = 0;  // of the file created, checked again in commit()
  bool committed_ = false;
};

// Writes bytes to path through an AtomicFile (the whole file, durably, or nothing).
void write_file_atomically(const std::string& path, std::string_view bytes);

// fsync() of a folder, so that a rename or a new entry in it survives a power cut. Error
// naming the folder on failure; a file system that cannot sync folders (EINVAL) is accepted.
void sync_folder(const std::string& dir);

// Creates a directory and its parents; Error naming the path on failure.
void make_dirs(const std::string& dir);

// What a path is when it is not a regular file: "a named pipe (FIFO)", "a folder", "a socket",
// "a character device", "a block device"; "" for a regular file and for a path that does not
// exist or cannot be examined (the caller's open reports those). Uses stat() (follows
// symlinks) and never opens the path, so a FIFO cannot block the caller. Readers of files
// (images, CSVs, models) check this before opening: a FIFO would block open() until a writer
// appears, a device could be read forever.
std::string special_file_kind(const std::string& path);

// SHA-256-free content fingerprint (FNV-1a 64 of the bytes: the FNV prime, and the offset
// basis 1469598103934665603, which is not the published one but is what every model's
// provenance has recorded, so it stays) as 16 hex digits; empty string when the file cannot be
// read or is not a regular file.
std::string file_fingerprint(const std::string& path);
// The same fingerprint of a string's bytes (what file_fingerprint gives for a file holding them).
std::string text_fingerprint(const std::string& bytes);

}  // namespace wmscene::util
