// io: the label CSV parser, the image loader (bad files of every kind) and the frame sources.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "io/frames.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

// A fresh folder per test, removed afterwards.
class IoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("wmscene-io-" + std::to_string(getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& bytes) const {
    std::ofstream(path(name), std::ios::binary) << bytes;
    return path(name);
  }
  // A textured colour image, so that JPEG/PNG data is not trivially small.
  static cv::Mat picture(int w, int h, int type = CV_8UC3) {
    cv::Mat m(h, w, type);
    cv::randu(m, 0, type == CV_16UC1 ? 65535 : 255);
    return m;
  }
  std::string encode(const std::string& name, const cv::Mat& m) const {
    EXPECT_TRUE(cv::imwrite(path(name), m));
    return path(name);
  }
  static std::string read_all(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  fs::path dir_;
};

// The message of the InputError that f throws ("" when it throws none).
template <class F>
std::string input_error(F&& f) {
  try {
    f();
  } catch (const util::InputError& e) {
    return e.what();
  }
  return "";
}

// ---- label CSVs ---------------------------------------------------------------------------

TEST_F(IoTest, LabelsParseColumnsAndResolvePaths) {
  const auto t = io::parse_labels("file,target,x\na.jpg,1,0.5\nsub/b.jpg,0,1.5\n", path("l.csv"), false);
  ASSERT_EQ(t.columns, (std::vector<std::string>{"target", "x"}));
  ASSERT_EQ(t.files.size(), 2u);
  EXPECT_EQ(t.paths[1], (dir_ / "sub/b.jpg").string());
  EXPECT_EQ(t.binary_column("target"), (std::vector<int>{1, 0}));
  EXPECT_EQ(t.cells[1][1], "1.5");
  EXPECT_EQ(t.row_of((dir_ / "sub/b.jpg").string()), 1);
  EXPECT_EQ(t.row_of("a.jpg"), 0);
  EXPECT_EQ(t.row_of("c.jpg"), -1);
}

TEST_F(IoTest, LabelsBomAndCrlfGiveTheSameTable) {
  const std::string plain = "file,target\na.jpg,1\nb.jpg,0\n";
  std::string crlf;
  for (char c : plain) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  const auto a = io::parse_labels(plain, "l.csv", false);
  const auto b = io::parse_labels("\xEF\xBB\xBF" + crlf, "l.csv", false);
  EXPECT_EQ(a.columns, b.columns);
  EXPECT_EQ(a.files, b.files);
  EXPECT_EQ(a.cells, b.cells);
  EXPECT_EQ(b.binary_column("target"), (std::vector<int>{1, 0}));
}

TEST_F(IoTest, LabelsQuotedFields) {
  const auto t = io::parse_labels("file,note\n\"a, \"\"b\"\".jpg\",\"x,y\"\n", "l.csv", false);
  ASSERT_EQ(t.files.size(), 1u);
  EXPECT_EQ(t.files[0], "a, \"b\".jpg");
  EXPECT_EQ(t.cells[0][0], "x,y");
  EXPECT_NE(input_error([] { io::parse_labels("file,note\n\"a.jpg,1\n", "l.csv", false); }).find("unterminated"),
            std::string::npos);
}

TEST_F(IoTest, LabelsMissingColumnNamesCsvAndColumn) {
  const auto t = io::parse_labels("file,target\na.jpg,1\n", "l.csv", false);
  const std::string e = input_error([&] { t.binary_column("ball_visible"); });
  EXPECT_NE(e.find("l.csv"), std::string::npos) << e;
  EXPECT_NE(e.find("ball_visible"), std::string::npos) << e;
  EXPECT_NE(e.find("target"), std::string::npos) << e;  // lists the columns it has
}

TEST_F(IoTest, LabelsNonBinaryValueNamesRowAndColumn) {
  for (const std::string v : {"2", "yes", "", "-1", "0.5", "01"}) {
    const auto t = io::parse_labels("file,target\na.jpg,1\nb.jpg," + v + "\n", "l.csv", false);
    const std::string e = input_error([&] { t.binary_column("target"); });
    EXPECT_NE(e.find("row 3"), std::string::npos) << v << ": " << e;
    EXPECT_NE(e.find("'target'"), std::string::npos) << v << ": " << e;
  }
}

TEST_F(IoTest, LabelsDuplicateRowsAndHeaderErrors) {
  EXPECT_NE(input_error([] { io::parse_labels("file,target\na.jpg,1\na.jpg,0\n", "l.csv", false); }).find("listed twice"),
            std::string::npos);
  EXPECT_NE(input_error([] { io::parse_labels("name,target\na.jpg,1\n", "l.csv", false); }).find("'file'"),
            std::string::npos);
  EXPECT_NE(input_error([] { io::parse_labels("file,t,t\na.jpg,1,1\n", "l.csv", false); }).find("twice"),
            std::string::npos);
  EXPECT_NE(input_error([] { io::parse_labels("file,target\na.jpg\n", "l.csv", false); }).find("line 2"),
            std::string::npos);
  EXPECT_NE(input_error([] { io::parse_labels("", "l.csv", false); }).find("empty"), std::string::npos);
  EXPECT_NE(input_error([] { io::parse_labels("file,target\n,1\n", "l.csv", false); }).find("empty file name"),
            std::string::npos);
}

TEST_F(IoTest, LabelsUnknownFileWhenChecked) {
  encode("a.png", picture(8, 8));
  const std::string csv = write("l.csv", "file,target\na.png,1\nmissing.png,0\n");
  const std::string e = input_error([&] { io::read_labels(csv, true); });
  EXPECT_NE(e.find("missing.png"), std::string::npos) << e;
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_EQ(io::read_labels(csv, false).files.size(), 2u);  // unchecked: kept
  EXPECT_NE(input_error([&] { io::read_labels(path("nope.csv")); }).find("nope.csv"), std::string::npos);
}

// ---- images -------------------------------------------------------------------------------

TEST_F(IoTest, ImageMissingEmptyNotAnImage) {
  std::string e = input_error([&] { io::load_image(path("none.jpg")); });
  EXPECT_NE(e.find("none.jpg"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
  e = input_error([&] { io::load_image(write("empty.jpg", "")); });
  EXPECT_NE(e.find("empty.jpg"), std::string::npos) << e;
  EXPECT_NE(e.find("0 bytes"), std::string::npos) << e;
  e = input_error([&] { io::load_image(write("text.png", "this is not an image\n")); });
  EXPECT_NE(e.find("text.png"), std::string::npos) << e;
  e = input_error([&] { io::load_image(dir_.string()); });
  EXPECT_NE(e.find("folder"), std::string::npos) << e;
}

TEST_F(IoTest, ImageTruncatedJpegAndPngAreRefused) {
  for (const std::string name : {"t.jpg", "t.png"}) {
    const std::string full = read_all(encode("full_" + name, picture(64, 48)));
    ASSERT_GT(full.size(), 200u);
    EXPECT_EQ(io::load_image(path("full_" + name)).cols, 64);
    for (const double keep : {0.5, 0.9}) {
      const std::string cut = write(name, full.substr(0, static_cast<size_t>(full.size() * keep)));
      const std::string e = input_error([&] { io::load_image(cut); });
      EXPECT_NE(e.find(name), std::string::npos) << name << " kept " << keep << ": '" << e << "'";
    }
  }
}

TEST_F(IoTest, ImageHugeHeaderRefusedBeforeDecoding) {
  // PNG signature + IHDR claiming 20000 x 20000 (no pixel data at all): the message must be the
  // size limit, which proves the header was read before any decoding or allocation.
  std::string png = "\x89PNG\r\n\x1a\n";
  png += std::string("\0\0\0\x0dIHDR", 8);
  png += std::string("\0\0\x4e\x20\0\0\x4e\x20\x08\x02\0\0\0", 13);
  png += std::string("\0\0\0\0", 4);
  std::string e = input_error([&] { io::load_image(write("huge.png", png)); });
  EXPECT_NE(e.find("huge.png"), std::string::npos) << e;
  EXPECT_NE(e.find("20000x20000"), std::string::npos) << e;
  EXPECT_EQ(io::image_header_size(path("huge.png")), cv::Size(20000, 20000));
  // JPEG: SOI, then SOF0 claiming 20000 x 20000.
  const std::string jpg = std::string("\xFF\xD8\xFF\xC0\x00\x11\x08\x4e\x20\x4e\x20\x03", 12) + std::string(12, '\x01');
  e = input_error([&] { io::load_image(write("huge.jpg", jpg)); });
  EXPECT_NE(e.find("20000x20000"), std::string::npos) << e;
  // The header reader agrees with real files.
  EXPECT_EQ(io::image_header_size(encode("r.png", picture(33, 21))), cv::Size(33, 21));
  EXPECT_EQ(io::image_header_size(encode("r.jpg", picture(33, 21))), cv::Size(33, 21));
  EXPECT_EQ(io::image_header_size(encode("r.bmp", picture(33, 21))), cv::Size(33, 21));
}

TEST_F(IoTest, ImageKindsLoadAsStored) {
  EXPECT_EQ(io::load_image(encode("one.png", picture(1, 1))).size(), cv::Size(1, 1));
  const cv::Mat grey = io::load_image(encode("grey.png", picture(20, 10, CV_8UC1)));
  EXPECT_EQ(grey.channels(), 1);
  const cv::Mat deep = io::load_image(encode("deep.png", picture(20, 10, CV_16UC1)));
  EXPECT_EQ(deep.depth(), CV_16U);
  const cv::Mat alpha = io::load_image(encode("alpha.png", picture(20, 10, CV_8UC4)));
  EXPECT_EQ(alpha.channels(), 4);
}

// ---- frame sources ------------------------------------------------------------------------

TEST_F(IoTest, SourceEmptyFolderAndMissingInput) {
  fs::create_directories(path("empty"));
  write("empty/readme.txt", "not an image");
  std::string e = input_error([&] { io::open_source(path("empty")); });
  EXPECT_NE(e.find("no images"), std::string::npos) << e;
  EXPECT_NE(e.find("--input"), std::string::npos) << e;
  e = input_error([&] { io::open_source(path("nothing")); });
  EXPECT_NE(e.find("does not exist"), std::string::npos) << e;
  EXPECT_NE(input_error([] { io::parse_on_bad_image("ignore"); }).find("--on-bad-image"), std::string::npos);
}

TEST_F(IoTest, SourceMixedGoodAndBadSkipOrFail) {
  fs::create_directories(path("mix"));
  encode("mix/a.png", picture(30, 20));
  write("mix/b.jpg", "");
  encode("mix/c.png", picture(30, 20));
  write("mix/d.png", "garbage");
  io::SourceOptions skip;
  skip.on_bad_image = io::OnBadImage::Skip;
  auto s = io::open_source(path("mix"), skip);
  EXPECT_EQ(s->size_hint(), 4);
  std::vector<std::string> got;
  std::vector<size_t> index;
  io::Frame f;
  while (s->next(f)) got.push_back(fs::path(f.source).filename().string()), index.push_back(f.index);
  EXPECT_EQ(got, (std::vector<std::string>{"a.png", "c.png"}));
  EXPECT_EQ(index, (std::vector<size_t>{0, 2}));
  EXPECT_EQ(s->skipped(), 2u);

  auto failing = io::open_source(path("mix"));
  ASSERT_TRUE(failing->next(f));
  const std::string e = input_error([&] { failing->next(f); });
  EXPECT_NE(e.find("b.jpg"), std::string::npos) << e;
}

TEST_F(IoTest, SourceNoReadableImage) {
  fs::create_directories(path("bad"));
  write("bad/a.jpg", "x");
  write("bad/b.png", "");
  io::SourceOptions skip;
  skip.on_bad_image = io::OnBadImage::Skip;
  auto s = io::open_source(path("bad"), skip);
  io::Frame f;
  EXPECT_FALSE(s->next(f));
  EXPECT_EQ(s->skipped(), 2u);
  EXPECT_NE(input_error([&] { io::open_source(path("bad"))->next(f); }).find("a.jpg"), std::string::npos);
}

TEST_F(IoTest, SourceManifestListsFilesInOrder) {
  encode("a.png", picture(30, 20));
  encode("b.png", picture(40, 20));
  const std::string csv = write("m.csv", "file\nb.png\na.png\nb2.png\n");
  io::SourceOptions skip;
  skip.on_bad_image = io::OnBadImage::Skip;
  auto s = io::open_source(csv, skip);
  io::Frame f;
  ASSERT_TRUE(s->next(f));
  EXPECT_EQ(f.image.cols, 40);
  ASSERT_TRUE(s->next(f));
  EXPECT_EQ(f.image.cols, 30);
  EXPECT_FALSE(s->next(f));
  EXPECT_EQ(s->skipped(), 1u);
  // With --on-bad-image fail the manifest's files are checked up front.
  EXPECT_NE(input_error([&] { io::open_source(csv); }).find("b2.png"), std::string::npos);
}

TEST_F(IoTest, SourceVideoThatEndsEarly) {
  // A video whose file is cut short: the frames before the cut, then a clean end of stream.
  const std::string avi = path("v.avi");
  {
    cv::VideoWriter w(avi, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(32, 24));
    if (!w.isOpened()) GTEST_SKIP() << "OpenCV cannot write MJPG here";
    for (int i = 0; i < 20; ++i) w.write(picture(32, 24));
  }
  const std::string full = read_all(avi);
  write("cut.avi", full.substr(0, full.size() / 2));
  auto s = io::open_source(path("cut.avi"));
  io::Frame f;
  size_t n = 0;
  while (s->next(f) && n < 100) ++n;
  EXPECT_GT(n, 0u);
  EXPECT_LT(n, 20u);
  EXPECT_FALSE(s->next(f));  // stays at the end, no spinning
}

}  // namespace
