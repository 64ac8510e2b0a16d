#include "util/fs.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "util/error.hpp"

namespace wmscene::util {

namespace fs = std::filesystem;

namespace {

std::string reason(int err) { return std::strerror(err); }

std::string folder_of(const std::string& path) {
  const fs::path p(path);
  return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

std::string random_hex() {
  static std::random_device rd;
  char hex[17];
  const unsigned long long v = (static_cast<unsigned long long>(rd()) << 32) ^ rd();
  std::snprintf(hex, sizeof hex, "%016llx", v);
  return std::string(hex, 12);
}

// write(2) with SIGXFSZ held back: past a file-size limit (RLIMIT_FSIZE) the kernel fails the
// write with EFBIG and sends this thread SIGXFSZ, whose default action kills the process (and
// would leave the temporary file behind). The signal raised by our own write is taken here,
// so the limit is reported like a full disk.
ssize_t write_holding_sigxfsz(int fd, const char* p, size_t n) {
  sigset_t xfsz, old;
  sigemptyset(&xfsz);
  sigaddset(&xfsz, SIGXFSZ);
  pthread_sigmask(SIG_BLOCK, &xfsz, &old);
  const ssize_t w = ::write(fd, p, n);
  const int err = errno;
  if (w < 0 && err == EFBIG && !sigismember(&old, SIGXFSZ)) {
    const timespec now{0, 0};
    while (sigtimedwait(&xfsz, nullptr, &now) == SIGXFSZ) {
    }
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  errno = err;
  return w;
}

}  // namespace

AtomicFile::AtomicFile(std::string target, const std::string& temp_suffix) : target_(std::move(target)) {
  const fs::path p(target_);
  if (p.has_parent_path() && !fs::exists(p.parent_path()))
    throw InputError(target_ + ": folder " + p.parent_path().string() + " does not exist");
  std::error_code ec;
  if (fs::is_directory(p, ec)) throw InputError(target_ + ": is a folder, not a file");
  const std::string stem = target_ + ".tmp." + std::to_string(getpid()) + ".";
  for (int attempt = 0;; ++attempt) {
    temp_ = stem + random_hex() + temp_suffix;
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
    if (fd_ >= 0) break;
    const int err = errno;
    if (err == EEXIST && attempt < 100) continue;
    temp_.clear();
    throw Error(target_ + ": cannot create a file in folder " + folder_of(target_) + ": " + reason(err));
  }
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int err = errno;
    throw Error(target_ + ": cannot stat the temporary file: " + reason(err));
  }
  dev_ = st.st_dev;
  ino_ = st.st_ino;
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_ && !temp_.empty()) ::unlink(temp_.c_str());
}

void AtomicFile::write(const void* data, size_t n) {
  if (fd_ < 0) throw Error(target_ + ": cannot write: the file is already closed");
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = write_holding_sigxfsz(fd_, p, std::min<size_t>(n, size_t(1) << 30));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int err = w < 0 ? errno : EIO;
      throw Error(target_ + ": cannot write: " + reason(err) + "; nothing was replaced");
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
}

void AtomicFile::commit() {
  if (committed_) return;
  if (fd_ < 0) throw Error(target_ + ": cannot commit: the file is already closed");
  // The data on disk first (a full disk or an I/O error can surface only here), then the name.
  if (::fsync(fd_) != 0 && errno != EINVAL) {
    const int err = errno;
    throw Error(target_ + ": cannot write the file to disk (fsync): " + reason(err) + "; nothing was replaced");
  }
  struct stat st {};
  if (::lstat(temp_.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_dev != dev_ || st.st_ino != ino_)
    throw Error(target_ + ": the temporary file " + temp_ + " was replaced or removed while it was written");
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) {
    const int err = errno;
    throw Error(target_ + ": cannot close the written file: " + reason(err) + "; nothing was replaced");
  }
  if (::rename(temp_.c_str(), target_.c_str()) != 0) {
    const int err = errno;
    throw Error(target_ + ": cannot move the finished file into place: " + reason(err));
  }
  committed_ = true;
  try {
    sync_folder(folder_of(target_));
  } catch (const Error& e) {
    throw Error(target_ + ": written and moved into place, but " + e.what());
  }
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  AtomicFile f(path);
  f.write(bytes);
  f.commit();
}

void sync_folder(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    throw Error(dir + ": cannot open the folder to sync it: " + reason(err));
  }
  const int r = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (r != 0 && err != EINVAL && err != ENOTSUP) throw Error(dir + ": cannot sync the folder (fsync): " + reason(err));
}

void make_dirs(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error(dir + ": cannot create folder: " + ec.message());
}

std::string special_file_kind(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode)) return {};
  if (S_ISFIFO(st.st_mode)) return "a named pipe (FIFO)";
  if (S_ISDIR(st.st_mode)) return "a folder";
  if (S_ISSOCK(st.st_mode)) return "a socket";
  if (S_ISCHR(st.st_mode)) return "a character device";
  if (S_ISBLK(st.st_mode)) return "a block device";
  return "not a regular file";
}

namespace {

constexpr uint64_t kFnvOffset = 1469598103934665603ULL, kFnvPrime = 1099511628211ULL;

uint64_t fnv1a(uint64_t h, const char* data, size_t n) {
  for (size_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * kFnvPrime;
  return h;
}

std::string hex16(uint64_t h) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

}  // namespace

std::string file_fingerprint(const std::string& path) {
  if (!special_file_kind(path).empty()) return "";  // a FIFO would block, a device never end
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  uint64_t h = kFnvOffset;
  char buf[1 << 16];
  while (in) {
    in.read(buf, sizeof buf);
    h = fnv1a(h, buf, static_cast<size_t>(in.gcount()));
  }
  return hex16(h);
}

std::string text_fingerprint(const std::string& bytes) { return hex16(fnv1a(kFnvOffset, bytes.data(), bytes.size())); }

}  // namespace wmscene::util
