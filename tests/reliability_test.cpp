// Reliability: the executables (build-model, runtime) on bad input of every kind, hostile
// files, a full disk and a read-only output folder, interruptions, OpenCL trouble, and
// determinism. Each failing command must exit 2 (1 when the disk fails it) with one line
// naming the file, field or option, and leave an existing output file as it was.
// docs/reliability.md lists every case with its expected outcome.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "model/model.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "ocl/ocl.hpp"
#endif

using namespace wmscene;
namespace fs = std::filesystem;
namespace h5 = util::h5;

namespace {

std::string bin_dir() {
  const char* b = std::getenv("WMSCENE_BIN");
  return b ? b : WMSCENE_BINARY_DIR "/bin";
}

std::string read_all(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void write_file(const std::string& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

struct Result {
  int rc = -1;
  std::string out, err;
};

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << "missing '" << (part) << "' in: " << (text)

// Each writer of the executables: its command line given the folder the output goes to, and
// the output's name there.
struct Writer {
  std::string name, file;
  std::vector<std::string> argv;
  std::string why;  // what its error says on a full disk, when not the system's reason
};

class Reliability : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = (fs::temp_directory_path() / ("wmscene-rel-" + std::to_string(getpid()))).string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    fs::permissions(dir_, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec | fs::perms::others_read |
                              fs::perms::others_exec);  // a child as another user reads the model (AReadOnlyFolder...)
    mounts_ = private_mounts_and_probe();
    if (!fs::exists(bin_dir() + "/runtime") || !fs::exists(bin_dir() + "/build-model") ||
        !fs::exists(bin_dir() + "/make-hallway")) {
      setup_error_ = "executables not found in " + bin_dir();
      return;
    }
    Result r = run(bin_dir() + "/make-hallway --preset percepts --out " + dir_ + "/h --seed 1 --size 240x160 --log-level quiet");
    if (r.rc != 0) { setup_error_ = "make-hallway failed: " + r.err; return; }
    // Six training images keep the build to about a second.
    std::string csv = "file,target\n";
    std::vector<std::string> train;
    for (const auto& e : fs::directory_iterator(dir_ + "/h/train"))
      if (e.path().extension() == ".jpg") train.push_back(e.path().string());
    std::sort(train.begin(), train.end());
    for (size_t i = 0; i < train.size(); i += 3) csv += train[i] + "," + std::to_string(i % 2) + "\n";
    write_file(dir_ + "/train.csv", csv);
    r = run(bin_dir() + "/build-model --units windows --images " + dir_ + "/train.csv --out " + dir_ + "/model.h5 --device scalar --log-level quiet");
    if (r.rc != 0) { setup_error_ = "build-model failed: " + r.err; return; }
    first_frame_ = train[0];
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  // A fixture that cannot be made is a failure of every test, never a skip: a broken
  // build-model or a missing executable must not pass as "skipped".
  void SetUp() override {
    if (!setup_error_.empty()) FAIL() << "setup failed: " << setup_error_;
  }

  // The test process gets a mount namespace of its own (when it may: root with CAP_SYS_ADMIN),
  // so the small and read-only tmpfs of the output tests are seen only by it and its children
  // and vanish with it whatever happens. True when a tmpfs could be mounted.
  static bool private_mounts_and_probe() {
    if (unshare(CLONE_NEWNS) != 0) return false;
    if (mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) return false;
    const std::string probe = dir_ + "/probe";
    fs::create_directories(probe);
    if (mount("tmpfs", probe.c_str(), "tmpfs", 0, "size=64k") != 0) return false;
    umount2(probe.c_str(), MNT_DETACH);
    fs::remove(probe);
    return true;
  }

  // Runs a shell command; stdout and stderr captured separately.
  static Result run(const std::string& cmd) {
    static int n = 0;
    const std::string o = dir_ + "/cmd" + std::to_string(++n) + ".out", e = dir_ + "/cmd" + std::to_string(n) + ".err";
    const int s = std::system((cmd + " > " + o + " 2> " + e).c_str());
    Result r;
    r.rc = WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
    r.out = read_all(o);
    r.err = read_all(e);
    return r;
  }
  static std::string runtime(const std::string& args) {
    return bin_dir() + "/runtime --model " + dir_ + "/model.h5 --device scalar --log-level quiet " + args;
  }
  // Runs cmd (which writes to `output`) against a pre-existing output file with known bytes:
  // expects exit 2, one error line containing every part, and the output file unchanged.
  static void expect_refused(const std::string& cmd, const std::string& output, const std::vector<std::string>& parts) {
    const std::string before = "known bytes " + std::to_string(getpid()) + "\n";
    write_file(output, before);
    const Result r = run(cmd);
    EXPECT_EQ(r.rc, 2) << cmd << "\n" << r.err;
    // One error line, "<program>: error: <message>" (warnings and libpng's own notes aside).
    const auto errors = error_lines(r.err);
    EXPECT_EQ(errors.size(), 1u) << "expected one error line on stderr:\n" << r.err;
    const std::string err = errors.empty() ? std::string() : errors.back();
    for (const auto& p : parts) EXPECT_HAS(err, p);
    EXPECT_EQ(read_all(output), before) << output << " was changed by " << cmd;
    for (const auto& e : fs::directory_iterator(fs::path(output).parent_path()))
      EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << "left " << e.path();
  }
  // The "<program>: error: <message>" lines of stderr (warnings and libpng's notes aside).
  static std::vector<std::string> error_lines(const std::string& err) {
    std::vector<std::string> v;
    std::istringstream in(err);
    for (std::string line; std::getline(in, line);)
      if (line.find(": error: ") != std::string::npos && line.find("[wmscene]") == std::string::npos) v.push_back(line);
    return v;
  }
  // Runs args (no shell) in a child that first calls prep (limits, another user); stdout and
  // stderr captured. prep returning false ends the child with 125.
  static Result run_argv(const std::vector<std::string>& args, const std::function<bool()>& prep = {}) {
    static int n = 0;
    const std::string o = dir_ + "/argv" + std::to_string(++n) + ".out", e = dir_ + "/argv" + std::to_string(n) + ".err";
    const pid_t pid = fork();
    if (pid == 0) {
      const int fo = open(o.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644), fe = open(e.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fo < 0 || fe < 0 || dup2(fo, 1) < 0 || dup2(fe, 2) < 0) _exit(126);
      if (prep && !prep()) _exit(125);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    int s = 0;
    waitpid(pid, &s, 0);
    Result r;
    r.rc = WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
    r.out = read_all(o);
    r.err = read_all(e);
    return r;
  }
  static std::string path(const std::string& name) { return dir_ + "/" + name; }
  static std::string mkdir(const std::string& name) {
    fs::remove_all(path(name));
    fs::create_directories(path(name));
    return path(name);
  }
  static cv::Mat picture(int w, int h, int type = CV_8UC3) {
    cv::Mat m(h, w, type);
    cv::randu(m, 0, type == CV_16UC1 ? 65535 : 255);
    return m;
  }
  static std::vector<nlohmann::json> json_lines(const std::string& p) {
    std::vector<nlohmann::json> v;
    std::istringstream in(read_all(p));
    std::string line;
    while (std::getline(in, line)) v.push_back(nlohmann::json::parse(line));  // throws on a partial line
    return v;
  }

  static std::vector<Writer> writers(const std::string& folder) {
    const std::string rt = bin_dir() + "/runtime", bm = bin_dir() + "/build-model";
    // Every blob a chunk (the paper's chunks): the 6 frames' JSON Lines then hold 6-9 KiB, more
    // than the 4 KiB a full disk leaves (two chunks a frame, the default, write about 4 KiB).
    const std::vector<std::string> run_frames = {rt, "--model", path("model.h5"), "--device", "scalar", "--log-level", "quiet",
                                                 "--input", dir_ + "/h/train", "--max-frames", "6",
                                                 "--chunks", "blobs", "--max-chunks", "0"};
    auto with = [](std::vector<std::string> v, std::initializer_list<std::string> more) {
      v.insert(v.end(), more);
      return v;
    };
    return {
        {"runtime --output", "results.jsonl", with(run_frames, {"--output", folder + "/results.jsonl"}), ""},
        {"runtime --overlay (PNG)", "overlay_00000.png", with(run_frames, {"--overlay", folder}), ""},
        // cv::VideoWriter reports no write error: the runtime reads the video back and counts
        // its frames, so the reason is not the system's.
        {"runtime --overlay (video)", "overlay.avi", with(run_frames, {"--overlay", folder + "/overlay.avi"}),
         "was not written completely"},
        {"runtime --save-model", "saved.h5", with(run_frames, {"--save-model", folder + "/saved.h5"}), ""},
        {"build-model", "model.h5",
         {bm, "--units", "windows", "--images", path("train.csv"), "--out", folder + "/model.h5", "--device", "scalar",
          "--log-level", "quiet"},
         ""},
        {"build-model features", "features.h5",
         {bm, "features", "--image", first_frame_, "--out", folder + "/features.h5", "--device", "scalar"}, ""},
    };
  }

  // The failed run of w into folder: exit 1, one error line naming the output and the reason,
  // the earlier file byte for byte as it was, no temporary file left.
  static void expect_write_failed(const Writer& w, const std::string& folder, const std::string& before, const Result& r,
                                  const std::string& why) {
    SCOPED_TRACE(w.name);
    const std::string file = folder + "/" + w.file;
    EXPECT_EQ(r.rc, 1) << r.err;
    const auto errors = error_lines(r.err);
    EXPECT_EQ(errors.size(), 1u) << "expected one error line on stderr:\n" << r.err;
    if (!errors.empty()) {
      EXPECT_HAS(errors[0], file);
      EXPECT_HAS(errors[0], why);
      std::cout << "[   NOTE   ] " << w.name << ": exit " << r.rc << ", " << errors[0] << "\n";
    }
    EXPECT_EQ(read_all(file), before) << file << " was changed";
    for (const auto& e : fs::directory_iterator(folder))
      EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << "left " << e.path();
  }
  static std::string earlier_bytes(const Writer& w) { return "earlier " + w.name + " output, " + std::string(100, 'e') + "\n"; }

  // A tmpfs mounted at dir for the scope (in the test's own mount namespace).
  struct Tmpfs {
    std::string dir;
    bool ok;
    Tmpfs(const std::string& d, const std::string& options) : dir(d), ok(mount("tmpfs", d.c_str(), "tmpfs", 0, options.c_str()) == 0) {}
    ~Tmpfs() {
      if (ok) umount2(dir.c_str(), MNT_DETACH);
    }
    bool read_only() const { return mount(nullptr, dir.c_str(), nullptr, MS_REMOUNT | MS_RDONLY, nullptr) == 0; }
  };
  // Fills the file system of dir until `leave` bytes are free.
  static void fill(const std::string& dir, off_t leave) {
    const int fd = open((dir + "/filler").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ASSERT_GE(fd, 0);
    const std::string block(1 << 16, '\0');
    off_t total = 0;
    for (ssize_t w; (w = write(fd, block.data(), block.size())) > 0;) total += w;
    EXPECT_EQ(errno, ENOSPC);
    EXPECT_EQ(ftruncate(fd, std::max<off_t>(0, total - leave)), 0);
    close(fd);
  }

  static std::string dir_, setup_error_, first_frame_;
  static bool mounts_;
};
std::string Reliability::dir_, Reliability::setup_error_, Reliability::first_frame_;
bool Reliability::mounts_ = false;

// ---- images -------------------------------------------------------------------------------

TEST_F(Reliability, BadImagesAreRefusedNamingTheFile) {
  const std::string d = mkdir("img");
  const std::string full_jpg = read_all(first_frame_);
  cv::imwrite(d + "/full.png", picture(64, 48));
  const std::string full_png = read_all(d + "/full.png");
  write_file(d + "/empty.jpg", "");
  write_file(d + "/cut.jpg", full_jpg.substr(0, full_jpg.size() / 2));
  write_file(d + "/cut.png", full_png.substr(0, full_png.size() / 2));
  write_file(d + "/text.jpg", "not an image at all\n");
  cv::imwrite(d + "/one.png", picture(1, 1));
  cv::imwrite(d + "/small.png", picture(12, 40));
  std::string huge = "\x89PNG\r\n\x1a\n" + std::string("\0\0\0\x0dIHDR\0\0\x4e\x20\0\0\x4e\x20\x08\x02\0\0\0\0\0\0\0", 25);
  write_file(d + "/huge.png", huge);
  const std::string out = path("img.jsonl");
  expect_refused(runtime("--input " + d + "/missing.jpg --output " + out), out, {"missing.jpg", "does not exist"});
  expect_refused(runtime("--input " + d + "/empty.jpg --output " + out), out, {"empty.jpg", "0 bytes"});
  expect_refused(runtime("--input " + d + "/cut.jpg --output " + out), out, {"cut.jpg", "truncated"});
  expect_refused(runtime("--input " + d + "/cut.png --output " + out), out, {"cut.png"});
  expect_refused(runtime("--input " + d + "/text.jpg --output " + out), out, {"text.jpg", "not a decodable image"});
  expect_refused(runtime("--input " + d + "/one.png --output " + out), out, {"one.png", "smaller than one window"});
  expect_refused(runtime("--input " + d + "/small.png --output " + out), out, {"small.png", "12x40"});
  expect_refused(runtime("--input " + d + "/huge.png --output " + out), out, {"huge.png", "20000x20000", "limit"});
  // build-model names the same files.
  expect_refused(bin_dir() + "/build-model --units windows --device scalar --log-level quiet --images " + d + " --out " + out, out,
                 {"cut.jpg"});
}

TEST_F(Reliability, GreyDeepAndAlphaImagesAreProcessed) {
  const std::string d = mkdir("kinds");
  const cv::Mat colour = cv::imread(first_frame_);
  cv::Mat grey, deep, alpha;
  cv::cvtColor(colour, grey, cv::COLOR_BGR2GRAY);
  colour.convertTo(deep, CV_16UC3, 257.0);
  cv::cvtColor(colour, alpha, cv::COLOR_BGR2BGRA);
  cv::imwrite(d + "/a_grey.png", grey);
  cv::imwrite(d + "/b_deep.png", deep);
  cv::imwrite(d + "/c_alpha.png", alpha);
  cv::imwrite(d + "/d_colour.png", colour);
  const Result r = run(runtime("--input " + d + " --output " + path("kinds.jsonl")));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto lines = json_lines(path("kinds.jsonl"));
  ASSERT_EQ(lines.size(), 5u);
  // 16-bit / 257 and alpha dropped give the very same pixels as the colour frame.
  EXPECT_EQ(lines[1]["chunks"], lines[3]["chunks"]);
  EXPECT_EQ(lines[2]["chunks"], lines[3]["chunks"]);
  EXPECT_EQ(lines[4].value("frames", 0), 4);
}

// ---- folders ------------------------------------------------------------------------------

TEST_F(Reliability, FoldersEmptyUnreadableMixed) {
  const std::string out = path("folder.jsonl");
  const std::string empty = mkdir("empty");
  expect_refused(runtime("--input " + empty + " --output " + out), out, {"--input", "holds no images"});
  expect_refused(bin_dir() + "/build-model --units windows --images " + empty + " --out " + out, out, {"--images", "no images"});
  const std::string bad = mkdir("bad");
  write_file(bad + "/a.jpg", "x");
  write_file(bad + "/b.png", "");
  expect_refused(runtime("--input " + bad + " --output " + out), out, {"a.jpg"});
  expect_refused(runtime("--on-bad-image skip --input " + bad + " --output " + out), out, {"--input", "no readable image"});
  expect_refused(bin_dir() + "/build-model --units windows --on-bad-image skip --log-level quiet --device scalar --images " + bad + " --out " + out,
                 out, {"--images"});

  const std::string mix = mkdir("mix");
  fs::copy_file(first_frame_, mix + "/a.jpg");
  write_file(mix + "/b.jpg", "");
  fs::copy_file(first_frame_, mix + "/c.jpg");
  write_file(mix + "/d.png", "garbage");
  expect_refused(runtime("--input " + mix + " --output " + out), out, {"b.jpg", "0 bytes"});
  const Result r = run(bin_dir() + "/runtime --model " + path("model.h5") + " --device scalar --on-bad-image skip --input " + mix +
                       " --output " + out);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_HAS(r.err, "b.jpg");  // each skipped file reported
  EXPECT_HAS(r.err, "d.png");
  const auto lines = json_lines(out);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines.back().value("skipped", -1), 2) << lines.back().dump();
}

// ---- label CSVs ---------------------------------------------------------------------------

TEST_F(Reliability, LabelCsvs) {
  const std::string d = mkdir("csv");
  fs::copy_file(first_frame_, d + "/a.jpg");
  fs::copy_file(first_frame_, d + "/b.jpg");
  const std::string out = path("csv.jsonl");
  auto with = [&](const std::string& name, const std::string& text, const std::string& target = "target") {
    write_file(d + "/" + name, text);
    return runtime("--input " + d + " --labels " + d + "/" + name + " --target " + target + " --output " + out);
  };
  expect_refused(with("nocol.csv", "file,other\na.jpg,1\nb.jpg,0\n"), out, {"nocol.csv", "no column 'target'"});
  expect_refused(with("value.csv", "file,target\na.jpg,1\nb.jpg,yes\n"), out, {"value.csv", "row 3", "'yes'"});
  expect_refused(with("dup.csv", "file,target\na.jpg,1\na.jpg,0\n"), out, {"dup.csv", "listed twice"});
  expect_refused(with("short.csv", "file,target\na.jpg\n"), out, {"short.csv", "line 2"});
  // Unknown file: build-model checks every file of its label CSV.
  write_file(d + "/unknown.csv", "file,target\na.jpg,1\nzzz.jpg,0\n");
  expect_refused(bin_dir() + "/build-model --units windows --log-level quiet --device scalar --images " + path("train.csv") + " --labels " + d +
                     "/unknown.csv --target target --out " + out,
                 out, {"unknown.csv", "zzz.jpg"});
  // BOM and CRLF are accepted and give the same result as the plain file.
  Result plain = run(with("plain.csv", "file,target\na.jpg,1\nb.jpg,0\n"));
  ASSERT_EQ(plain.rc, 0) << plain.err;
  const std::string a = read_all(out);
  Result bom = run(with("bom.csv", "\xEF\xBB\xBF" "file,target\r\na.jpg,1\r\nb.jpg,0\r\n"));
  ASSERT_EQ(bom.rc, 0) << bom.err;
  auto decisions = [](const std::string& text) {  // timings differ run to run
    std::istringstream in(text);
    std::string l, keep;
    while (std::getline(in, l)) {
      const auto j = nlohmann::json::parse(l);
      keep += j.value("label", std::string("-")) + j.value("decision", nlohmann::json()).dump() + ";";
    }
    return keep;
  };
  EXPECT_HAS(decisions(a), "target");
  EXPECT_EQ(decisions(a), decisions(read_all(out)));
}

// ---- models -------------------------------------------------------------------------------

TEST_F(Reliability, HostileModels) {
  const std::string out = path("m.jsonl");
  const std::string good = read_all(path("model.h5"));
  write_file(path("cut.h5"), good.substr(0, good.size() / 2));
  expect_refused(bin_dir() + "/runtime --log-level quiet --model " + path("cut.h5") + " --input " + first_frame_ + " --output " + out,
                 out, {"cut.h5"});
  write_file(path("csv.h5"), "file,target\n");
  expect_refused(bin_dir() + "/runtime --log-level quiet --model " + path("csv.h5") + " --input " + first_frame_ + " --output " + out,
                 out, {"csv.h5", "not an HDF5 file"});
  // A features file is HDF5 but not a model.
  ASSERT_EQ(run(bin_dir() + "/build-model features --device scalar --image " + first_frame_ + " --out " + path("f.h5")).rc, 0);
  expect_refused(bin_dir() + "/runtime --log-level quiet --model " + path("f.h5") + " --input " + first_frame_ + " --output " + out,
                 out, {"f.h5", "'format'"});
  // Tree and percept ids out of range (every other field: tests/model_test.cpp).
  fs::copy_file(path("model.h5"), path("tree.h5"), fs::copy_options::overwrite_existing);
  {
    h5::Handle f(H5Fopen(path("tree.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    h5::Handle g(H5Gopen2(f.id(), "tree", H5P_DEFAULT));
    auto members = h5::read<int64_t>(g.id(), "members", "tree", {h5::kAny});
    members[0] = 1 << 30;
    H5Ldelete(g.id(), "members", H5P_DEFAULT);
    h5::write(g.id(), "members", members);
  }
  expect_refused(bin_dir() + "/runtime --log-level quiet --model " + path("tree.h5") + " --input " + first_frame_ + " --output " + out,
                 out, {"tree.h5", "/tree"});
  // A file on which libhdf5 1.10.8 itself overflows a heap buffer (found by fuzz-model): the
  // model is read in a child process, so the runtime refuses it like any bad file (under ASan
  // the child's crash is reported as "the HDF5 reader crashed on this file").
  const std::string hostile = WMSCENE_SOURCE_DIR "/fuzz/hdf5-crashes/model-attr-overflow.h5";
  expect_refused(bin_dir() + "/runtime --log-level quiet --model " + hostile + " --input " + first_frame_ + " --output " + out,
                 out, {"model-attr-overflow.h5"});
}

// A model whose classifiers do not match its percept table (or whose table has two percepts
// of one name, or frames outside its training files) is refused when it loads (exit 2 naming
// the field), instead of throwing at the first frame.
TEST_F(Reliability, ClassifierVocabulariesMustMatchThePerceptTable) {
  const Result b = run(bin_dir() + "/build-model --units windows --log-level quiet --device scalar --seed 3 --images " + path("train.csv") +
                       " --labels " + path("train.csv") + " --target target --train-trials 10 --out " + path("cls.h5"));
  ASSERT_EQ(b.rc, 0) << b.err;
  const Result ok = run(bin_dir() + "/runtime --log-level quiet --device scalar --model " + path("cls.h5") + " --input " +
                       first_frame_ + " --output " + path("cls.jsonl"));  // the model as built loads and runs
  ASSERT_EQ(ok.rc, 0) << ok.err;
  auto edited = [&](const std::string& name, const std::string& group, const std::string& dataset,
                    const std::function<void(std::vector<std::string>&)>& edit) {
    fs::copy_file(path("cls.h5"), path(name), fs::copy_options::overwrite_existing);
    h5::Handle f(H5Fopen(path(name).c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    h5::Handle g(H5Gopen2(f.id(), group.c_str(), H5P_DEFAULT));
    auto v = h5::read_strings(g.id(), dataset, name);
    edit(v);
    H5Ldelete(g.id(), dataset.c_str(), H5P_DEFAULT);
    h5::write_strings(g.id(), dataset, v);
    return path(name);
  };
  auto refused = [&](const std::string& model, const std::vector<std::string>& parts) {
    const std::string out = path("cls-bad.jsonl");
    expect_refused(bin_dir() + "/runtime --log-level quiet --device scalar --model " + model + " --input " + first_frame_ +
                       " --output " + out,
                   out, parts);
  };
  const auto rename_first = [](std::vector<std::string>& v) { v.at(0) = "percept_renamed"; };
  refused(edited("cls-perceptron.h5", "classifiers/perceptron", "percepts", rename_first),
          {"cls-perceptron.h5", ":/classifiers/perceptron:percepts", "percept_renamed"});
  {  // the SVM one percept short (its names and weights agree with each other, not with the table)
    const std::string svm = edited("cls-svm.h5", "classifiers/svm", "percepts", [](std::vector<std::string>& v) { v.pop_back(); });
    h5::Handle f(H5Fopen(svm.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    h5::Handle g(H5Gopen2(f.id(), "classifiers/svm", H5P_DEFAULT));
    auto w = h5::read<double>(g.id(), "weights", "svm", {h5::kAny});
    w.pop_back();
    H5Ldelete(g.id(), "weights", H5P_DEFAULT);
    h5::write(g.id(), "weights", w);
  }
  refused(path("cls-svm.h5"), {"cls-svm.h5", ":/classifiers/svm:percepts", "the table has"});
  // The SVM's names are checked, not only their count.
  refused(edited("cls-svm-name.h5", "classifiers/svm", "percepts", rename_first),
          {"cls-svm-name.h5", ":/classifiers/svm:percepts", "percept_renamed"});
  refused(edited("cls-wm.h5", "classifiers/wm", "percepts", rename_first), {"cls-wm.h5", ":/classifiers/wm", "percept_renamed"});
  refused(edited("cls-names.h5", "percepts", "name", [](std::vector<std::string>& v) { v.at(1) = v.at(0); }),
          {"cls-names.h5", ":/percepts:name", "names two percepts"});
  {
    fs::copy_file(path("cls.h5"), path("cls-frames.h5"), fs::copy_options::overwrite_existing);
    h5::Handle f(H5Fopen(path("cls-frames.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    h5::Handle g(H5Gopen2(f.id(), "percepts", H5P_DEFAULT));
    auto frames = h5::read<int32_t>(g.id(), "frames", "percepts", {h5::kAny});
    frames.at(0) = 999999;
    H5Ldelete(g.id(), "frames", H5P_DEFAULT);
    h5::write(g.id(), "frames", frames);
  }
  refused(path("cls-frames.h5"), {"cls-frames.h5", ":/percepts:frames", "999999", "outside provenance/files"});
}

TEST_F(Reliability, ModelWindowLargerThanTheFrames) {
  const Result b = run(bin_dir() + "/build-model --units windows --log-level quiet --device scalar --window 24 --shift 16 --images " +
                       path("train.csv") + " --out " + path("w24.h5"));
  ASSERT_EQ(b.rc, 0) << b.err;
  const std::string d = mkdir("tiny");
  cv::imwrite(d + "/f20.png", picture(20, 20));
  const std::string out = path("w24.jsonl");
  expect_refused(bin_dir() + "/runtime --log-level quiet --device scalar --model " + path("w24.h5") + " --input " + d + " --output " + out,
                 out, {"f20.png", "20x20", "24x24"});
}

// ---- options ------------------------------------------------------------------------------

TEST_F(Reliability, OptionsOutOfRange) {
  const std::string out = path("opt.out");
  const std::string bm = bin_dir() + "/build-model --units windows --log-level quiet --device scalar --images " + path("train.csv") + " --out " + out;
  expect_refused(bm + " --window 0", out, {"window"});
  expect_refused(bm + " --window 1000", out, {"window"});
  expect_refused(bm + " --shift 0", out, {"shift"});
  expect_refused(bm + " --threads 0", out, {"threads"});
  expect_refused(bm + " --threads 100000", out, {"threads"});
  expect_refused(bm + " --labels " + path("train.csv") + " --target target --wm-size 9", out, {"wm"});
  expect_refused(bm + " --labels " + path("train.csv") + " --target target --epsilon 1.5", out, {"epsilon"});
  expect_refused(bm + " --window abc", out, {"--window"});
  expect_refused(bin_dir() + "/build-model --units windows --images " + path("train.csv") + " --out " + out + " --device gpu", out, {"--device"});
  // Keypoints are the default units: a window option without --units windows is refused, not
  // ignored, and the message says how to get windows.
  const std::string bm_default = bin_dir() + "/build-model --log-level quiet --images " + path("train.csv") + " --out " + out;
  expect_refused(bm_default + " --bins 10x5x5", out, {"--bins", "the default", "--units windows"});
  expect_refused(bm_default + " --units orb --window 24", out, {"--window", "--units windows"});
  const std::string rt = runtime("--input " + first_frame_ + " --output " + out);
  expect_refused(rt + " --wm-size 7", out, {"--wm-size"});
  expect_refused(rt + " --epsilon 2", out, {"--epsilon"});
  expect_refused(rt + " --threads 0", out, {"--threads"});
  expect_refused(rt + " --connectivity 5", out, {"connectivity"});
  expect_refused(rt + " --on-bad-image maybe", out, {"--on-bad-image"});
}

// ---- outputs on a full disk and in a read-only folder ----------------------------------------

// Full disk, two ways: a small tmpfs filled up to 4 KiB (where the test may mount one: root
// with CAP_SYS_ADMIN), and always a child under a 4 KiB RLIMIT_FSIZE. The limit is the soft
// one only: the model loader's child raises its own limit for the memfd it streams the model
// through (util::run_isolated), so the limit binds the outputs, not the model load.
TEST_F(Reliability, AFullDiskFailsTheRunAndKeepsTheEarlierFile) {
  std::vector<std::string> routes;
  if (mounts_) routes.push_back("tmpfs");
  routes.push_back("rlimit");
  for (const auto& route : routes) {
    for (size_t i = 0; i < 6; ++i) {
      const std::string folder = mkdir("full-" + route + "-" + std::to_string(i));
      const Writer w = writers(folder)[i];
      SCOPED_TRACE(route);
      const std::string before = earlier_bytes(w);
      std::unique_ptr<Tmpfs> disk;
      if (route == "tmpfs") {
        disk = std::make_unique<Tmpfs>(folder, "size=1m");
        ASSERT_TRUE(disk->ok) << std::strerror(errno);
      }
      write_file(folder + "/" + w.file, before);
      std::function<bool()> prep;
      if (route == "tmpfs") {
        fill(folder, 4096);
      } else {
        prep = [] {
          const rlimit lim{4096, RLIM_INFINITY};
          return setrlimit(RLIMIT_FSIZE, &lim) == 0;
        };
      }
      const Result r = run_argv(w.argv, prep);
      expect_write_failed(w, folder, before, r, !w.why.empty() ? w.why : route == "tmpfs" ? "No space left on device" : "File too large");
    }
  }
  std::cout << "[   NOTE   ] full disk routes: " << (mounts_ ? "a 1 MiB tmpfs filled to 4 KiB free, " : "no tmpfs (cannot mount), ")
            << "RLIMIT_FSIZE 4 KiB\n";
}

// Read-only folder: a tmpfs remounted read-only (root may write anywhere else), and a folder
// of mode 0555, which binds root only when the command runs as another user (uid 65534 here).
TEST_F(Reliability, AReadOnlyFolderFailsTheRunAndKeepsTheEarlierFile) {
  std::vector<std::string> routes;
  if (mounts_) routes.push_back("ro-tmpfs");
  routes.push_back("mode-0555");
  const bool root = geteuid() == 0;
  for (const auto& route : routes) {
    for (size_t i = 0; i < 6; ++i) {
      const std::string folder = mkdir("ro-" + route + "-" + std::to_string(i));
      const Writer w = writers(folder)[i];
      SCOPED_TRACE(route);
      const std::string before = earlier_bytes(w);
      std::unique_ptr<Tmpfs> disk;
      if (route == "ro-tmpfs") {
        disk = std::make_unique<Tmpfs>(folder, "size=1m,mode=0755");
        ASSERT_TRUE(disk->ok) << std::strerror(errno);
      }
      write_file(folder + "/" + w.file, before);
      std::function<bool()> prep;
      if (route == "ro-tmpfs") {
        ASSERT_TRUE(disk->read_only()) << std::strerror(errno);
      } else {
        fs::permissions(folder, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read | fs::perms::group_exec |
                                    fs::perms::others_read | fs::perms::others_exec);
        if (root) prep = [] { return setgid(65534) == 0 && setuid(65534) == 0; };
      }
      const Result r = run_argv(w.argv, prep);
      expect_write_failed(w, folder, before, r, route == "ro-tmpfs" ? "Read-only file system" : "Permission denied");
      if (route == "mode-0555") fs::permissions(folder, fs::perms::owner_all, fs::perm_options::add);
    }
  }
  std::cout << "[   NOTE   ] read-only routes: " << (mounts_ ? "a tmpfs remounted read-only, " : "no tmpfs (cannot mount), ")
            << "a folder of mode 0555" << (root ? " with the command run as uid 65534" : "") << "\n";
}

// The same writers with room to write: every output is made, whole, and no temporary file is
// left (so the failures above come from the disk, not from the command lines).
TEST_F(Reliability, WithRoomEveryWriterSucceeds) {
  for (size_t i = 0; i < 6; ++i) {
    const std::string folder = mkdir("room-" + std::to_string(i));
    const Writer w = writers(folder)[i];
    SCOPED_TRACE(w.name);
    write_file(folder + "/" + w.file, earlier_bytes(w));
    const Result r = run_argv(w.argv);
    EXPECT_EQ(r.rc, 0) << r.err;
    const std::string bytes = read_all(folder + "/" + w.file);
    EXPECT_GT(bytes.size(), 4096u);  // larger than the room the failure tests leave
    EXPECT_NE(bytes, earlier_bytes(w));
    for (const auto& e : fs::directory_iterator(folder))
      EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << "left " << e.path();
  }
  EXPECT_EQ(json_lines(path("room-0/results.jsonl")).back().value("frames", 0),
            static_cast<int>(json_lines(path("room-0/results.jsonl")).size() - 1));
  EXPECT_NO_THROW(model::load_model(path("room-3/saved.h5")));
  EXPECT_NO_THROW(model::load_model(path("room-4/model.h5")));
  EXPECT_TRUE(cv::VideoCapture(path("room-2/overlay.avi")).isOpened());
}

// ---- OpenCL -------------------------------------------------------------------------------

TEST_F(Reliability, OpenClNoPlatform) {
  const std::string vendors = mkdir("no-vendors");
  const std::string env = "OCL_ICD_VENDORS=" + vendors + " OCL_ICD_FILENAMES= ";
  const std::string base = bin_dir() + "/runtime --model " + path("model.h5") + " --input " + first_frame_;
  const Result a = run(env + base + " --device auto --output " + path("ocl.jsonl"));
  ASSERT_EQ(a.rc, 0) << a.err;
  size_t warnings = 0;  // warning lines about OpenCL
  std::istringstream in(a.err);
  for (std::string line; std::getline(in, line);)
    if (line.find("warning") != std::string::npos && line.find("OpenCL") != std::string::npos) ++warnings;
  EXPECT_EQ(warnings, 1u) << a.err;
  const std::string out = path("ocl2.jsonl");
  expect_refused(env + base + " --log-level quiet --device opencl --output " + out, out, {"--device opencl", "no OpenCL platform"});
}

#ifdef WMSCENE_HAVE_OPENCL
TEST_F(Reliability, OpenClKernelBuildFailureAndOutOfMemory) {
  const auto devs = ocl::list_devices();
  if (devs.empty()) GTEST_SKIP() << "no OpenCL device here";
  ocl::Context ctx(devs.front());
  try {
    ctx.program("features.cl", "-Dfloat=wmscene_no_such_type");  // the source no longer compiles
    ADD_FAILURE() << "a broken build option was accepted";
  } catch (const ocl::OclError& e) {
    EXPECT_HAS(e.what(), "clBuildProgram");
    EXPECT_HAS(e.what(), "features.cl");
    EXPECT_EQ(util::exit_code_for(e), 1);
  }
  // A buffer larger than the device allows fails as an OclError, not a crash.
  EXPECT_THROW(ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(devs.front().max_alloc) * 4 + 4096), ocl::OclError);
}
#endif

// ---- interruptions ------------------------------------------------------------------------

// A folder of n symlinks to the training frames.
std::string looped_folder(const std::string& dir, const std::string& src, size_t n) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<std::string> frames;
  for (const auto& e : fs::directory_iterator(src))
    if (e.path().extension() == ".jpg") frames.push_back(e.path().string());
  std::sort(frames.begin(), frames.end());
  for (size_t i = 0; i < n; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "f%06zu.jpg", i);
    fs::create_symlink(frames[i % frames.size()], fs::path(dir) / name);
  }
  return dir;
}

// A command started in the background whose stderr the test reads through a pipe, so that it
// can act when the command says where it is (instead of guessing with a sleep).
class Spawned {
 public:
  explicit Spawned(const std::vector<std::string>& args) {
    int p[2];
    if (pipe2(p, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(p[1], STDERR_FILENO);
      const int null = open("/dev/null", O_WRONLY);
      dup2(null, STDOUT_FILENO);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(p[1]);
    fd_ = p[0];
  }
  ~Spawned() {
    if (pid_ > 0 && !reaped_) {
      kill(pid_, SIGKILL);
      finish();
    }
    if (fd_ >= 0) close(fd_);
  }
  // Reads stderr until a whole line holding `part` has arrived (true), or end of file or the
  // timeout (false).
  bool wait_for_line(const std::string& part, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const size_t at = err_.find(part);
      if (at != std::string::npos && err_.find('\n', at) != std::string::npos) return true;
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count();
      if (left <= 0 || !read_some(static_cast<int>(left))) return false;
    }
  }
  // Reads stderr to its end and reaps the command: its exit code (128 + signal when killed).
  int finish() {
    while (read_some(-1)) {
    }
    int s = 0;
    waitpid(pid_, &s, 0);
    reaped_ = true;
    return WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
  }
  pid_t pid() const { return pid_; }
  const std::string& err() const { return err_; }

 private:
  bool read_some(int timeout_ms) {
    if (fd_ < 0) return false;
    pollfd pfd{fd_, POLLIN, 0};
    const int r = poll(&pfd, 1, timeout_ms);
    if (r < 0 && errno == EINTR) return true;
    if (r <= 0) return false;
    char buf[4096];
    const ssize_t n = read(fd_, buf, sizeof buf);
    if (n < 0 && errno == EINTR) return true;
    if (n <= 0) {
      close(fd_);
      fd_ = -1;
      return false;
    }
    err_.append(buf, static_cast<size_t>(n));
    return true;
  }
  pid_t pid_ = -1;
  int fd_ = -1;
  bool reaped_ = false;
  std::string err_;
};

TEST_F(Reliability, RuntimeStopsCleanlyOnSigintAndSigterm) {
  const std::string frames = looped_folder(path("loop"), dir_ + "/h/train", 400);
  for (const int sig : {SIGINT, SIGTERM}) {
    const std::string out = path("sig.jsonl"), saved = path("saved.h5");
    fs::remove(out);
    write_file(saved, "old model bytes");
    Spawned rt({bin_dir() + "/runtime", "--model", path("model.h5"), "--device", "scalar", "--input", frames, "--output", out,
                "--save-model", saved, "--log-level", "info"});
    // The runtime says when the model is loaded and the frames start; then wait until the
    // first result line is written (the temporary output file grows), and signal.
    ASSERT_TRUE(rt.wait_for_line("loaded in", std::chrono::seconds(60))) << rt.err();
    const auto t0 = std::chrono::steady_clock::now();
    bool flowing = false;
    while (!flowing && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30)) {
      for (const auto& e : fs::directory_iterator(dir_))
        if (e.path().filename().string().rfind("sig.jsonl.tmp.", 0) == 0 && fs::file_size(e.path()) > 0) flowing = true;
      if (!flowing) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_TRUE(flowing) << rt.err();
    kill(rt.pid(), sig);
    const int rc = rt.finish();
    EXPECT_EQ(rc, 128 + sig) << rt.err();
    const auto lines = json_lines(out);  // every line parses: no half line
    ASSERT_GE(lines.size(), 2u);
    EXPECT_LT(lines.size(), 401u);
    EXPECT_TRUE(lines.back().value("interrupted", false)) << lines.back().dump();
    EXPECT_EQ(lines.back().value("frames", 0), static_cast<int>(lines.size() - 1));
    EXPECT_NO_THROW(model::load_model(saved));  // the saved model is whole
  }
}

TEST_F(Reliability, BuildModelInterruptedWritesNoModel) {
  const std::string frames = looped_folder(path("loopb"), dir_ + "/h/train", 120);
  const std::string out = path("interrupted.h5");
  write_file(out, "previous model bytes");
  Spawned bm({bin_dir() + "/build-model", "--units", "windows", "--images", frames, "--out", out, "--device", "scalar",
              "--log-level", "info"});
  // Signalled once it says that it is extracting the features of the 120 images.
  ASSERT_TRUE(bm.wait_for_line("features of 120 images", std::chrono::seconds(60))) << bm.err();
  kill(bm.pid(), SIGINT);
  const int rc = bm.finish();
  EXPECT_EQ(rc, 130) << bm.err();
  EXPECT_HAS(bm.err(), "interrupted");
  EXPECT_EQ(read_all(out), "previous model bytes");
  for (const auto& e : fs::directory_iterator(dir_)) EXPECT_EQ(e.path().filename().string().find("interrupted.h5.tmp"), std::string::npos);
}

// The processes whose parent is pid (from /proc/*/stat).
std::vector<pid_t> children_of(pid_t pid) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const std::string stat = read_all(e.path().string() + "/stat");
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream in(stat.substr(close + 1));
    std::string state;
    long long ppid = 0;
    if (in >> state >> ppid && ppid == pid) out.push_back(static_cast<pid_t>(std::stoll(name)));
  }
  return out;
}

TEST_F(Reliability, CtrlCDuringAHungModelLoadStopsAtOnce) {
  // libhdf5 loops on this file in its metadata cache, allocating as it goes: the reader child
  // runs for about 2 s until it reaches its memory limit (RLIMIT_AS; before that limit it ran
  // into the 30 s timeout). SIGINT as soon as the reader child exists (found in /proc, polled
  // every 5 ms, so well inside those 2 s): the runtime kills it and exits 130 at once, with
  // one line that says so, and leaves no process behind.
  const std::string hang = std::string(WMSCENE_SOURCE_DIR) + "/fuzz/hdf5-crashes/model-cache-timeout.h5";
  ASSERT_TRUE(fs::exists(hang)) << hang;
  const std::string out = path("hung.jsonl");
  write_file(out, "earlier results\n");
  Spawned rt({bin_dir() + "/runtime", "--model", hang, "--device", "scalar", "--input", first_frame_, "--output", out, "--log-level", "quiet"});
  std::vector<pid_t> reader;
  const auto t0 = std::chrono::steady_clock::now();
  while (reader.empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) {
    reader = children_of(rt.pid());
    if (reader.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(reader.size(), 1u) << "the runtime started no reader child";
  const auto signalled = std::chrono::steady_clock::now();
  kill(rt.pid(), SIGINT);
  const int rc = rt.finish();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count();
  EXPECT_EQ(rc, 130) << rt.err();
  EXPECT_LT(took, 5.0) << "the stop waited for the reader's timeout";
  const auto errors = error_lines(rt.err());
  ASSERT_EQ(errors.size(), 1u) << rt.err();
  EXPECT_HAS(errors[0], "model-cache-timeout.h5: stopped by SIGINT while the HDF5 reader was reading it");
  EXPECT_EQ(read_all(out), "earlier results\n");
  EXPECT_NE(kill(reader[0], 0), 0) << "the reader child " << reader[0] << " is still there";
}

TEST_F(Reliability, NamedPipesAreRefusedWithoutBlocking) {
  // A FIFO as --model, --input, --labels or build-model's --images: exit 2 at once, one line
  // naming it (an open would block until a writer appears; `timeout` catches a hang).
  const std::string pipe_h5 = path("pipe.h5"), pipe_csv = path("pipe.csv"), pipe_any = path("pipe");
  for (const auto& p : {pipe_h5, pipe_csv, pipe_any}) ASSERT_EQ(mkfifo(p.c_str(), 0600), 0) << p;
  const std::string out = path("pipe.jsonl");
  const std::string t = "timeout 20 ";
  expect_refused(t + bin_dir() + "/runtime --log-level quiet --model " + pipe_h5 + " --input " + first_frame_ + " --output " + out, out,
                 {pipe_h5 + ": is a named pipe (FIFO), not a regular file"});
  expect_refused(t + runtime("--input " + pipe_any + " --output " + out), out, {"--input: '" + pipe_any + "' is a named pipe (FIFO)"});
  expect_refused(t + runtime("--input " + pipe_csv + " --output " + out), out, {"--input: '" + pipe_csv + "' is a named pipe (FIFO)"});
  expect_refused(t + runtime("--input " + first_frame_ + " --labels " + pipe_csv + " --target target --output " + out), out,
                 {pipe_csv + ": is a named pipe (FIFO), not a label CSV file"});
  expect_refused(t + bin_dir() + "/build-model --units windows --device scalar --log-level quiet --images " + pipe_csv + " --out " + out, out,
                 {pipe_csv, "named pipe"});
}

TEST_F(Reliability, VideoThatEndsEarlyEndsWithTheSummary) {
  const std::string avi = path("v.avi");
  {
    cv::VideoWriter w(avi, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(240, 160));
    if (!w.isOpened()) GTEST_SKIP() << "OpenCV cannot write MJPG here";
    const cv::Mat f = cv::imread(first_frame_);
    for (int i = 0; i < 20; ++i) w.write(f);
  }
  const std::string bytes = read_all(avi);
  write_file(path("cut.avi"), bytes.substr(0, bytes.size() / 2));
  const Result r = run(runtime("--input " + path("cut.avi") + " --output " + path("v.jsonl")));
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto lines = json_lines(path("v.jsonl"));
  ASSERT_GE(lines.size(), 2u);
  EXPECT_LT(lines.size(), 21u);
  EXPECT_EQ(lines.back().value("frames", 0), static_cast<int>(lines.size() - 1));
}

// ---- determinism --------------------------------------------------------------------------

// Every dataset of an HDF5 file, as bytes (strings joined), by path.
std::map<std::string, std::string> datasets(const std::string& file) {
  std::map<std::string, std::string> out;
  h5::Handle f = h5::open_file(file);
  struct Ctx { hid_t file; std::map<std::string, std::string>* out; } ctx{f.id(), &out};
  H5Ovisit(f.id(), H5_INDEX_NAME, H5_ITER_NATIVE,
           [](hid_t, const char* name, const H5O_info_t* info, void* p) -> herr_t {
             if (info->type != H5O_TYPE_DATASET) return 0;
             auto* c = static_cast<Ctx*>(p);
             h5::Handle ds(H5Dopen2(c->file, name, H5P_DEFAULT));
             h5::Handle type(H5Dget_type(ds.id()));
             h5::Handle space(H5Dget_space(ds.id()));
             const hssize_t n = H5Sget_simple_extent_npoints(space.id());
             std::string bytes;
             if (H5Tget_class(type.id()) == H5T_STRING) {
               const std::string parent = fs::path(std::string("/") + name).parent_path().string();
               h5::Handle g(H5Gopen2(c->file, parent.c_str(), H5P_DEFAULT));
               for (const auto& s : h5::read_strings(g.id(), fs::path(name).filename().string(), name)) bytes += s + '\n';
             } else {
               h5::Handle native(H5Tget_native_type(type.id(), H5T_DIR_ASCEND));
               bytes.resize(static_cast<size_t>(n) * H5Tget_size(native.id()));
               if (n > 0) H5Dread(ds.id(), native.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data());
             }
             (*c->out)[name] = bytes;
             return 0;
           },
           &ctx);
  return out;
}

TEST_F(Reliability, SameInputsGiveTheSameModel) {
  const std::string cmd = bin_dir() + "/build-model --units windows --log-level quiet --seed 3 --images " + path("train.csv") + " --labels " +
                          path("train.csv") + " --target target --train-trials 10";
  ASSERT_EQ(run(cmd + " --device scalar --out " + path("det1.h5")).rc, 0);
  ASSERT_EQ(run(cmd + " --device scalar --out " + path("det2.h5")).rc, 0);
  const auto a = datasets(path("det1.h5")), b = datasets(path("det2.h5"));
  ASSERT_GT(a.size(), 15u);
  EXPECT_TRUE(std::any_of(a.begin(), a.end(), [](const auto& kv) { return kv.first.rfind("classifiers/wm/", 0) == 0; }));
  for (const auto& [name, bytes] : a) EXPECT_TRUE(b.count(name) && b.at(name) == bytes) << name << " differs between runs";
  EXPECT_EQ(a.size(), b.size());

  // Scalar vs OpenCL: colour-only features are integer counts, equal on both paths, so every
  // other field must be equal too. Skipped only where the runtime finds no OpenCL device; a
  // failing OpenCL build or a difference fails.
  ASSERT_EQ(run(cmd + " --gabor-set 0 --device scalar --out " + path("det3.h5")).rc, 0);
  const Result devices = run(bin_dir() + "/runtime --list-devices");
  ASSERT_EQ(devices.rc, 0) << devices.err;
  if (devices.out.find("opencl:") == std::string::npos) GTEST_SKIP() << "runtime --list-devices: " << devices.out;
  const Result o = run(cmd + " --gabor-set 0 --device opencl --out " + path("det4.h5"));
  ASSERT_EQ(o.rc, 0) << "build-model --device opencl failed where runtime --list-devices shows a device:\n"
                     << devices.out << o.err;
  const auto c = datasets(path("det3.h5")), d = datasets(path("det4.h5"));
  for (const char* f : {"database/hist_indptr", "database/hist_indices", "database/hist_counts"}) {
    ASSERT_TRUE(c.count(f) && d.count(f)) << f << " is missing";
    EXPECT_TRUE(c.at(f) == d.at(f)) << f << " differs between the scalar and the OpenCL features";
  }
  for (const auto& [name, bytes] : c)
    if (name.rfind("provenance/", 0) != 0) {
      EXPECT_TRUE(d.count(name) && d.at(name) == bytes) << name << ": scalar vs OpenCL";
    }
}

}  // namespace
