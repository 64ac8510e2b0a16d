// util::AtomicFile, write_file_atomically, sync_folder and the in-memory HDF5 writer: a file is
// written whole or not at all, a failed write (full disk, file-size limit, read-only folder)
// is an Error naming the file and leaves the earlier file byte for byte as it was and no
// temporary file, and the temporary file cannot be redirected by a planted file or symlink.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/h5.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << "missing '" << (part) << "' in: " << (text)

std::string read_all(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
void write_plain(const std::string& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

// Names in dir that look like a temporary file of AtomicFile.
std::vector<std::string> temporaries(const std::string& dir) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) v.push_back(e.path().string());
  return v;
}

// Runs fn in a forked child; returns its exit status (128 + signal when killed) and what it
// wrote to `message` through a pipe.
int in_child(const std::function<int(std::string& message)>& fn, std::string* message) {
  int p[2];
  if (pipe(p) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    close(p[0]);
    std::string m;
    int rc = 99;
    try {
      rc = fn(m);
    } catch (const std::exception& e) {
      m = std::string("unexpected exception: ") + e.what();
    }
    if (!m.empty() && ::write(p[1], m.data(), m.size()) < 0) rc = 98;
    _exit(rc);
  }
  close(p[1]);
  std::string got;
  char buf[4096];
  for (ssize_t n; (n = read(p[0], buf, sizeof buf)) > 0;) got.append(buf, static_cast<size_t>(n));
  close(p[0]);
  int s = 0;
  waitpid(pid, &s, 0);
  if (message) *message = got;
  return WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
}

// In the child: a private mount namespace, so that mounts vanish with it.
bool private_mounts() {
  return unshare(CLONE_NEWNS) == 0 && mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) == 0;
}

bool can_mount_tmpfs(const std::string& probe) {
  fs::create_directories(probe);
  const int rc = in_child([&](std::string&) {
    if (!private_mounts() || mount("tmpfs", probe.c_str(), "tmpfs", 0, "size=64k") != 0) return 77;
    return 0;
  }, nullptr);
  return rc == 0;
}

// The write that must fail, and what must hold afterwards, run in the child: the AtomicFile
// throws an Error naming the target and the reason, the earlier bytes stay, no temporary file.
int write_must_fail(const std::string& target, const std::string& bytes, const std::string& why, std::string& m) {
  const std::string before = read_all(target);
  try {
    util::AtomicFile f(target);
    f.write(bytes);
    f.commit();
    m = "the write of " + std::to_string(bytes.size()) + " bytes to " + target + " succeeded";
    return 1;
  } catch (const util::InputError& e) {
    m = std::string("an InputError instead of an Error: ") + e.what();
    return 2;
  } catch (const util::Error& e) {
    m = e.what();
  }
  if (m.find(target) == std::string::npos || m.find(why) == std::string::npos) return 3;
  if (read_all(target) != before) return 4;
  if (!temporaries(fs::path(target).parent_path().string()).empty()) return 5;
  return 0;
}

class UtilFs : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (fs::temp_directory_path() / ("wmscene-fs-" + std::to_string(getpid()))).string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_ + "/ro", fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(dir_);
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

TEST_F(UtilFs, WritesTheWholeFileAndLeavesNoTemporary) {
  const std::string target = path("out.bin");
  write_plain(target, "earlier");
  std::string temp;
  {
    util::AtomicFile f(target);
    temp = f.temp_path();
    EXPECT_EQ(fs::path(temp).parent_path(), fs::path(target).parent_path());  // same folder: rename is atomic
    EXPECT_NE(temp, target + ".tmp." + std::to_string(getpid()));           // not the predictable name
    struct stat st {};
    ASSERT_EQ(lstat(temp.c_str(), &st), 0);
    EXPECT_TRUE(S_ISREG(st.st_mode));
    f.write(std::string(100000, 'x'));
    f.write("tail", 4);
    EXPECT_EQ(read_all(target), "earlier");  // nothing replaced before commit()
    f.commit();
    EXPECT_TRUE(f.committed());
    EXPECT_EQ(f.fd(), -1);
  }
  EXPECT_EQ(read_all(target), std::string(100000, 'x') + "tail");
  EXPECT_FALSE(fs::exists(temp));
  EXPECT_TRUE(temporaries(dir_).empty());
  // The mode of a new file is the usual 0666 less the umask (as an ofstream would make it).
  const mode_t mask = umask(0);
  umask(mask);
  EXPECT_EQ(static_cast<mode_t>(fs::status(target).permissions()), 0666 & ~mask);
}

TEST_F(UtilFs, DestroyedWithoutCommitKeepsTheEarlierFile) {
  const std::string target = path("keep.bin");
  write_plain(target, "earlier bytes");
  {
    util::AtomicFile f(target);
    f.write(std::string(5000, 'y'));
  }
  EXPECT_EQ(read_all(target), "earlier bytes");
  EXPECT_TRUE(temporaries(dir_).empty());
}

TEST_F(UtilFs, TwoWritersOfOneTargetDoNotShareATemporary) {
  const std::string target = path("two.bin");
  util::AtomicFile a(target), b(target);
  EXPECT_NE(a.temp_path(), b.temp_path());
  a.write("a");
  b.write("bb");
  a.commit();
  b.commit();
  EXPECT_EQ(read_all(target), "bb");
  EXPECT_TRUE(temporaries(dir_).empty());
}

TEST_F(UtilFs, APlantedSymlinkIsNotFollowed) {
  // The name the writer used before (<target>.tmp.<pid>), and the target itself, as symlinks
  // to a victim file: the victim is never written.
  const std::string target = path("out.jsonl"), victim = path("victim");
  write_plain(victim, "victim bytes");
  fs::create_symlink(victim, target + ".tmp." + std::to_string(getpid()));
  fs::create_symlink(victim, target);
  util::write_file_atomically(target, "new bytes");
  EXPECT_EQ(read_all(victim), "victim bytes");
  EXPECT_FALSE(fs::is_symlink(target));  // the link was replaced, not written through
  EXPECT_EQ(read_all(target), "new bytes");
}

TEST_F(UtilFs, ATemporaryReplacedWhileWritingIsNotMovedIntoPlace) {
  const std::string target = path("swap.bin"), victim = path("victim");
  write_plain(target, "earlier");
  write_plain(victim, "victim bytes");
  util::AtomicFile f(target);
  f.write("mine");
  fs::remove(f.temp_path());
  fs::create_symlink(victim, f.temp_path());
  try {
    f.commit();
    ADD_FAILURE() << "a replaced temporary file was committed";
  } catch (const util::Error& e) {
    EXPECT_HAS(e.what(), target);
    EXPECT_HAS(e.what(), "was replaced");
  }
  EXPECT_EQ(read_all(target), "earlier");
  EXPECT_EQ(read_all(victim), "victim bytes");
}

TEST_F(UtilFs, AMissingFolderIsBadUsage) {
  try {
    util::AtomicFile f(path("nope/out.bin"));
    ADD_FAILURE() << "no error for a missing folder";
  } catch (const util::InputError& e) {
    EXPECT_HAS(e.what(), "nope");
    EXPECT_HAS(e.what(), "does not exist");
  }
  EXPECT_THROW(util::AtomicFile f(dir_), util::InputError);  // a folder as the target
}

// A full disk, every way this machine allows: always a file-size limit (RLIMIT_FSIZE, which
// needs no privilege: the write fails with EFBIG, and the SIGXFSZ the kernel sends must not
// kill the process), and a small tmpfs where the test may mount one (root with CAP_SYS_ADMIN;
// in a child with a mount namespace of its own).
TEST_F(UtilFs, AFullDiskIsAnErrorAndKeepsTheEarlierFile) {
  {
    SCOPED_TRACE("RLIMIT_FSIZE");
    const std::string target = path("limited.bin");
    write_plain(target, "earlier bytes under the limit");
    std::string m;
    const int rc = in_child([&](std::string& msg) {
      const rlimit lim{8192, RLIM_INFINITY};
      if (setrlimit(RLIMIT_FSIZE, &lim) != 0) return 70;
      return write_must_fail(target, std::string(100000, 'z'), "File too large", msg);
    }, &m);
    EXPECT_EQ(rc, 0) << "child: " << m << " (128 + " << SIGXFSZ << " = killed by SIGXFSZ)";
    EXPECT_HAS(m, target);
    EXPECT_EQ(read_all(target), "earlier bytes under the limit");
    EXPECT_TRUE(temporaries(dir_).empty());
    std::cout << "[   NOTE   ] full disk: an 8 KiB RLIMIT_FSIZE; the error was: " << m << "\n";
  }
  if (!can_mount_tmpfs(path("probe"))) {
    std::cout << "[   NOTE   ] full disk: no tmpfs route (cannot mount here: needs CAP_SYS_ADMIN)\n";
    return;
  }
  SCOPED_TRACE("tmpfs");
  const std::string mnt = path("full");
  fs::create_directories(mnt);
  const std::string target = mnt + "/out.bin";
  std::string m;
  const int rc = in_child([&](std::string& msg) {
    if (!private_mounts() || mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=64k") != 0) return 77;
    write_plain(target, "earlier bytes on the small disk");
    // 64 KiB of disk, 200 KiB to write: the write is cut by ENOSPC.
    const int r = write_must_fail(target, std::string(200000, 'f'), "No space left on device", msg);
    // Once the space is free again the same writer works.
    if (r == 0) util::write_file_atomically(target, std::string(1000, 'g'));
    if (r == 0 && read_all(target) != std::string(1000, 'g')) return 6;
    return r;
  }, &m);
  EXPECT_EQ(rc, 0) << "child: " << m;
  EXPECT_HAS(m, target);
  std::cout << "[   NOTE   ] full disk: a 64 KiB tmpfs; the error was: " << m << "\n";
}

TEST_F(UtilFs, AReadOnlyFolderIsAnErrorAndKeepsTheEarlierFile) {
  // Every route this machine allows: a tmpfs remounted read-only (root with CAP_SYS_ADMIN),
  // and a folder of mode 0555, which binds root only when the write runs as another user (a
  // child as uid 65534).
  std::vector<std::string> routes;
  if (geteuid() == 0 && can_mount_tmpfs(path("probe"))) routes.push_back("a tmpfs remounted read-only");
  routes.push_back(geteuid() == 0 ? "a folder of mode 0555, the write as uid 65534" : "a folder of mode 0555");
  for (size_t i = 0; i < routes.size(); ++i) {
    SCOPED_TRACE(routes[i]);
    const std::string ro = path("ro"), target = ro + "/out.bin";
    fs::remove_all(ro);
    fs::create_directories(ro);
    std::string m;
    int rc = 0;
    if (routes[i].rfind("a tmpfs", 0) == 0) {
      rc = in_child([&](std::string& msg) {
        if (!private_mounts() || mount("tmpfs", ro.c_str(), "tmpfs", 0, "size=64k") != 0) return 77;
        write_plain(target, "earlier bytes");
        if (mount(nullptr, ro.c_str(), nullptr, MS_REMOUNT | MS_RDONLY, nullptr) != 0) return 78;
        return write_must_fail(target, "new bytes", "Read-only file system", msg);
      }, &m);
    } else {
      write_plain(target, "earlier bytes");
      fs::permissions(dir_, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec | fs::perms::others_read |
                                fs::perms::others_exec);
      fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read | fs::perms::group_exec |
                              fs::perms::others_read | fs::perms::others_exec);
      rc = in_child([&](std::string& msg) {
        if (geteuid() == 0 && (setgid(65534) != 0 || setuid(65534) != 0)) return 79;
        return write_must_fail(target, "new bytes", "Permission denied", msg);
      }, &m);
      EXPECT_EQ(read_all(target), "earlier bytes");
      fs::permissions(ro, fs::perms::owner_all, fs::perm_options::add);
    }
    EXPECT_EQ(rc, 0) << m;
    EXPECT_HAS(m, target);
    std::cout << "[   NOTE   ] read-only folder: " << routes[i] << "; the error was: " << m << "\n";
  }
}

TEST_F(UtilFs, SyncFolder) {
  EXPECT_NO_THROW(util::sync_folder(dir_));
  try {
    util::sync_folder(path("missing"));
    ADD_FAILURE() << "no error for a missing folder";
  } catch (const util::Error& e) {
    EXPECT_HAS(e.what(), path("missing"));
  }
}

// HDF5 files built in memory: nothing on disk until the bytes are written, and the bytes are
// an ordinary HDF5 file.
TEST_F(UtilFs, Hdf5MemoryFileImageIsAnOrdinaryFile) {
  namespace h5 = util::h5;
  const std::string target = path("mem.h5");
  std::vector<char> image;
  {
    h5::Handle f = h5::create_memory_file(target);
    h5::write_attr(f.id(), "format", std::string("test"));
    std::vector<float> values(50000);
    for (size_t i = 0; i < values.size(); ++i) values[i] = static_cast<float>(i) * 0.5f;
    h5::write(f.id(), "values", values, {500, 100});
    image = h5::file_image(f.id(), target);
  }
  EXPECT_FALSE(fs::exists(target));  // the memory file touched no disk
  ASSERT_GT(image.size(), 1000u);
  util::write_file_atomically(target, std::string_view(image.data(), image.size()));
  h5::Handle f = h5::open_file(target);
  EXPECT_EQ(h5::read_attr_string(f.id(), "format", target), "test");
  std::vector<hsize_t> dims;
  const auto back = h5::read<float>(f.id(), "values", target, {h5::kAny, h5::kAny}, &dims);
  ASSERT_EQ(back.size(), 50000u);
  EXPECT_EQ(dims, (std::vector<hsize_t>{500, 100}));
  EXPECT_EQ(back[12345], 12345 * 0.5f);
}

}  // namespace

TEST_F(UtilFs, FingerprintsOfAFileAndOfItsBytesAgree) {
  // FNV-1a 64 with the project's offset basis (util/fs.hpp): the empty input is the basis,
  // "a" is (basis ^ 0x61) * 1099511628211 mod 2^64.
  EXPECT_EQ(util::text_fingerprint(""), "14650fb0739d0383");
  EXPECT_EQ(util::text_fingerprint("a"), "44bd8ad473cd9906");
  std::string big(200000, 'x');  // more than one 64 KiB read
  for (size_t i = 0; i < big.size(); i += 7) big[i] = static_cast<char>(i % 251);
  write_plain(path("f.bin"), big);
  EXPECT_EQ(util::file_fingerprint(path("f.bin")), util::text_fingerprint(big));
  EXPECT_NE(util::text_fingerprint(big), util::text_fingerprint(big.substr(1)));
  EXPECT_EQ(util::file_fingerprint(path("missing.bin")), "");
}
