// io: the label CSV parser, the image loader (bad files of every kind) and the frame sources.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <spdlog/sinks/ostream_sink.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <sstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "io/frames.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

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

// What the library logs while it lives (an extra sink on the library's logger, at info level).
class LogCapture {
 public:
  LogCapture() : sink_(std::make_shared<spdlog::sinks::ostream_sink_mt>(out_)) {
    util::set_log_level("info");
    util::log().sinks().push_back(sink_);
  }
  ~LogCapture() {
    auto& sinks = util::log().sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }
  std::string text() {
    util::log().flush();
    return out_.str();
  }

 private:
  std::ostringstream out_;
  std::shared_ptr<spdlog::sinks::ostream_sink_mt> sink_;
};

size_t count_of(const std::string& text, const std::string& part) {
  size_t n = 0;
  for (size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++n;
  return n;
}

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

TEST_F(IoTest, LabelsOutsideTheCsvsFolderAreResolvedAndSaid) {
  // The rule: `file` is joined to the CSV's folder as written (`..` included), an absolute one
  // used as it is; both are accepted, counted, and said in one line.
  fs::create_directories(path("m/sub"));
  encode("up.png", picture(30, 20));
  encode("abs.png", picture(31, 20));
  encode("m/in.png", picture(32, 20));
  encode("m/x.png", picture(33, 20));
  const std::string abs_outside = path("abs.png"), abs_inside = path("m/x.png");
  const std::string csv = write("m/l.csv", "file,target\n../up.png,1\n" + abs_outside + ",0\nsub/../in.png,1\n" + abs_inside + ",0\n");
  LogCapture log;
  const io::LabelTable t = io::read_labels(csv, true);
  ASSERT_EQ(t.paths.size(), 4u);
  EXPECT_EQ(t.paths[0], path("m") + "/../up.png");
  EXPECT_EQ(t.paths[1], abs_outside);
  EXPECT_EQ(t.paths[2], path("m") + "/sub/../in.png");
  EXPECT_EQ(t.paths[3], abs_inside);
  EXPECT_EQ(t.outside, 2u);  // ../up.png and the absolute path beside m/; not sub/../in.png, not m/x.png
  EXPECT_EQ(t.first_outside, "../up.png");
  const std::string said = log.text();
  EXPECT_NE(said.find(csv + ": 2 of 4 files lie outside the CSV's folder (absolute or through '..'), used as written, e.g. '../up.png' -> " +
                      path("m") + "/../up.png"),
            std::string::npos)
      << said;
  // The frames are the files named, in order.
  auto s = io::open_source(csv);
  io::Frame f;
  std::vector<int> widths;
  while (s->next(f)) widths.push_back(f.image.cols);
  EXPECT_EQ(widths, (std::vector<int>{30, 31, 32, 33}));
  // A CSV whose files all stay inside says nothing.
  LogCapture quiet;
  io::read_labels(write("m/inside.csv", "file\nx.png\nsub/../in.png\n"), true);
  EXPECT_EQ(quiet.text().find("outside"), std::string::npos) << quiet.text();
  // A missing file outside is named with the path looked for.
  const std::string e = input_error([&] { io::read_labels(write("m/gone.csv", "file\n../../nowhere.png\n"), true); });
  EXPECT_NE(e.find("file '../../nowhere.png' does not exist (looked for " + path("m") + "/../../nowhere.png)"), std::string::npos) << e;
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

// Little-endian / big-endian header fields.
std::string le(uint64_t v, int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  return s;
}
std::string be(uint64_t v, int n) {
  std::string s = le(v, n);
  std::reverse(s.begin(), s.end());
  return s;
}

TEST_F(IoTest, ImageHugeBmpPnmTiffHeadersRefusedBeforeDecoding) {
  // Headers that declare 20000 x 20000 (400 M pixels) with no pixel data: the message must be
  // the size limit, read from the header, not a decoder's failure (or its allocation).
  std::vector<std::pair<std::string, std::string>> huge;
  // BMP, BITMAPINFOHEADER, negative height (top-down).
  huge.emplace_back("info.bmp", "BM" + le(54, 4) + le(0, 4) + le(54, 4) + le(40, 4) + le(20000, 4) +
                                    le(static_cast<uint32_t>(-20000), 4) + le(1, 2) + le(24, 2) + std::string(24, '\0'));
  // BMP, the old BITMAPCOREHEADER (16-bit sizes): 65535 x 65535.
  huge.emplace_back("core.bmp", "BM" + le(26, 4) + le(0, 4) + le(26, 4) + le(12, 4) + le(65535, 2) + le(65535, 2) +
                                    le(1, 2) + le(24, 2));
  huge.emplace_back("p6.ppm", "P6\n20000 20000\n255\n");
  huge.emplace_back("p5.pgm", "P5 # a comment\n20000\n20000 255\n");
  // TIFF, both byte orders, SHORT and LONG sizes; BigTIFF with LONG8.
  huge.emplace_back("ii.tif", "II" + le(42, 2) + le(8, 4) + le(2, 2) + le(256, 2) + le(3, 2) + le(1, 4) + le(20000, 4) +
                                  le(257, 2) + le(4, 2) + le(1, 4) + le(20000, 4) + le(0, 4));
  huge.emplace_back("mm.tiff", "MM" + be(42, 2) + be(8, 4) + be(2, 2) + be(256, 2) + be(4, 2) + be(1, 4) + be(20000, 4) +
                                   be(257, 2) + be(3, 2) + be(1, 4) + be(20000, 2) + be(0, 2) + be(0, 4));
  huge.emplace_back("big.tif", "II" + le(43, 2) + le(8, 2) + le(0, 2) + le(16, 8) + le(2, 8) + le(256, 2) + le(16, 2) +
                                   le(1, 8) + le(20000, 8) + le(257, 2) + le(16, 2) + le(1, 8) + le(20000, 8) + le(0, 8));
  for (const auto& [name, bytes] : huge) {
    const std::string f = write(name, bytes);
    const cv::Size want = name == "core.bmp" ? cv::Size(65535, 65535) : cv::Size(20000, 20000);
    EXPECT_EQ(io::image_header_size(f), want) << name;
    const std::string e = input_error([&] { io::load_image(f); });
    EXPECT_NE(e.find(name), std::string::npos) << e;
    EXPECT_NE(e.find(std::to_string(want.width) + "x" + std::to_string(want.height) + " is larger than the limit"), std::string::npos)
        << name << ": " << e;
  }
  // A TIFF whose first IFD has no ImageWidth: refused, not decoded blind.
  const std::string nosize = write("nosize.tif", "II" + le(42, 2) + le(8, 4) + le(1, 2) + le(259, 2) + le(3, 2) + le(1, 4) +
                                                     le(1, 4) + le(0, 4));
  EXPECT_NE(input_error([&] { io::load_image(nosize); }).find("nosize.tif: not a decodable image (its TIFF header gives no image size)"),
            std::string::npos);
  // The header reader agrees with files OpenCV writes, and they load.
  for (const std::string name : {"r.tif", "r.tiff", "r.ppm", "r.pgm", "r.bmp"}) {
    const cv::Mat m = picture(33, 21, name == "r.pgm" ? CV_8UC1 : CV_8UC3);
    const std::string f = encode(name, m);
    EXPECT_EQ(io::read_image_header(f).format, io::format_of_extension(f)) << name;
    EXPECT_EQ(io::image_header_size(f), cv::Size(33, 21)) << name;
    EXPECT_EQ(io::load_image(f).size(), cv::Size(33, 21)) << name;
  }
  // Big-endian TIFF as libtiff writes it is not produced by OpenCV; the MM header above covers it.
}

TEST_F(IoTest, ImageContentDecidesNotTheExtension) {
  LogCapture log;
  // A PNG named .jpg and a JPEG named .png: decoded as what they hold, and said.
  const std::string png = read_all(encode("real.png", picture(30, 20)));
  const std::string jpg = read_all(encode("real.jpg", picture(30, 20)));
  const std::string png_as_jpg = write("png_named.jpg", png);
  const std::string jpg_as_png = write("jpg_named.png", jpg);
  EXPECT_EQ(io::load_image(png_as_jpg).size(), cv::Size(30, 20));
  EXPECT_EQ(io::load_image(jpg_as_png).size(), cv::Size(30, 20));
  const std::string said = log.text();
  EXPECT_NE(said.find(png_as_jpg + ": the content is a PNG image, the extension says JPEG; decoded as PNG"), std::string::npos) << said;
  EXPECT_NE(said.find(jpg_as_png + ": the content is a JPEG image, the extension says PNG; decoded as JPEG"), std::string::npos) << said;
  // Files that match their extension are not mentioned.
  EXPECT_EQ(io::load_image(path("real.png")).size(), cv::Size(30, 20));
  EXPECT_EQ(said.find("real.png"), std::string::npos) << said;
  // A whole folder of them does not flood the log: 5 named, then one line, then silence.
  for (int i = 0; i < 8; ++i) io::load_image(write("many" + std::to_string(i) + ".bmp", png));
  const std::string all = log.text();
  EXPECT_EQ(count_of(all, "the content is a"), 5u) << all;
  EXPECT_EQ(count_of(all, "further images whose content does not match their extension are not reported"), 1u) << all;
  // Content OpenCV would decode but whose size the loader cannot check first (PAM, here
  // declaring 100000 x 100000) is refused by its content, whatever the extension says.
  const std::string pam_small = "P7\nWIDTH 4\nHEIGHT 4\nDEPTH 3\nMAXVAL 255\nTUPLTYPE RGB\nENDHDR\n" + std::string(48, '\x40');
  const std::string pam_huge = "P7\nWIDTH 100000\nHEIGHT 100000\nDEPTH 3\nMAXVAL 255\nTUPLTYPE RGB\nENDHDR\n" + std::string(48, '\x40');
  for (const auto& [name, bytes] : {std::pair<std::string, std::string>{"pam.png", pam_small}, {"pam.ppm", pam_huge}}) {
    const std::string f = write(name, bytes);
    const std::string e = input_error([&] { io::load_image(f); });
    EXPECT_EQ(e, f + ": not a decodable image (unknown format: the content is not PNG, JPEG, BMP, PBM/PGM/PPM or TIFF)");
  }
  if (!cv::imread(path("pam.png"), cv::IMREAD_UNCHANGED).empty())
    std::printf("[   NOTE   ] OpenCV itself decodes the small PAM: the refusal above is the loader's\n");
}

// Runs f in another thread and returns its InputError message; fails (and unblocks f by
// opening the FIFOs for writing) when f has not returned within 5 s.
template <class F>
std::string refused_without_blocking(F f, const std::vector<std::string>& fifos) {
  auto done = std::async(std::launch::async, [&] { return input_error(f); });
  if (done.wait_for(std::chrono::seconds(5)) != std::future_status::ready) {
    ADD_FAILURE() << "blocked on a FIFO";
    for (const auto& p : fifos) {
      const int fd = ::open(p.c_str(), O_WRONLY | O_NONBLOCK);
      if (fd >= 0) ::close(fd);
    }
  }
  return done.get();
}

TEST_F(IoTest, FifoGivenAsImageCsvOrInputIsRefusedWithoutBlocking) {
  const std::string img = path("frame.jpg"), csv = path("labels.csv"), stream = path("stream");
  for (const auto& p : {img, csv, stream}) ASSERT_EQ(::mkfifo(p.c_str(), 0600), 0) << p;
  const std::vector<std::string> fifos{img, csv, stream};
  EXPECT_EQ(refused_without_blocking([&] { io::load_image(img); }, fifos), img + ": is a named pipe (FIFO), not an image file");
  EXPECT_EQ(refused_without_blocking([&] { io::read_labels(csv, false); }, fifos),
            csv + ": is a named pipe (FIFO), not a label CSV file");
  for (const auto& p : {img, csv, stream}) {
    const std::string e = refused_without_blocking([&] { io::open_source(p); }, fifos);
    EXPECT_EQ(e.rfind("--input: '" + p + "' is a named pipe (FIFO), not a folder, manifest, image or video file", 0), 0u) << e;
  }
  // In a folder a FIFO is not listed as an image; in a manifest it is a bad image (skipped or
  // fatal as --on-bad-image says), never opened.
  fs::create_directories(path("only_fifo"));
  ASSERT_EQ(::mkfifo(path("only_fifo/a.png").c_str(), 0600), 0);
  EXPECT_NE(refused_without_blocking([&] { io::open_source(path("only_fifo")); }, {path("only_fifo/a.png")}).find("holds no images"),
            std::string::npos);
  encode("good.png", picture(30, 20));
  const std::string manifest = write("m.csv", "file\nframe.jpg\ngood.png\n");
  io::SourceOptions skip;
  skip.on_bad_image = io::OnBadImage::Skip;
  auto fut = std::async(std::launch::async, [&] {
    auto s = io::open_source(manifest, skip);
    io::Frame f;
    std::vector<std::string> got;
    while (s->next(f)) got.push_back(fs::path(f.source).filename().string());
    return std::make_pair(got, s->skipped());
  });
  ASSERT_EQ(fut.wait_for(std::chrono::seconds(5)), std::future_status::ready) << "blocked on a FIFO in a manifest";
  const auto [got, skipped] = fut.get();
  EXPECT_EQ(got, std::vector<std::string>{"good.png"});
  EXPECT_EQ(skipped, 1u);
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

TEST_F(IoTest, VideoFramesLargerThanTheLimitAreRefused) {
  // Video frames have the images' pixel limit; a stream that declares larger frames is refused
  // when it is opened, before a frame is decoded. (A limit lowered to 32 x 24 - 1 pixels stands
  // in for a 40 M pixel video, which would take minutes to write here.)
  EXPECT_EQ(io::SourceOptions{}.max_frame_pixels, io::kMaxImagePixels);
  const std::string avi = path("v.avi");
  {
    cv::VideoWriter w(avi, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(32, 24));
    if (!w.isOpened()) GTEST_SKIP() << "OpenCV cannot write MJPG here";
    for (int i = 0; i < 5; ++i) w.write(picture(32, 24));
  }
  io::SourceOptions o;
  o.max_frame_pixels = 32 * 24 - 1;
  EXPECT_EQ(input_error([&] { io::open_source(avi, o); }),
            "--input: '" + avi + "' has frames of 32x24, larger than the limit of 767 pixels");
  o.max_frame_pixels = 32 * 24;
  auto s = io::open_source(avi, o);
  io::Frame f;
  size_t n = 0;
  while (s->next(f)) ++n;
  EXPECT_EQ(n, 5u);
}

}  // namespace

// --camera-timeout: a live source that stops delivering ends after the timeout, sleeping between
// tries; one that delivers late within it goes on.
TEST(CameraTimeout, AStalledSourceEndsAfterTheTimeoutWithoutSpinning) {
  int calls = 0, tries = 0;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(io::read_with_timeout([&] { ++calls; return false; }, 0.3, 10, &tries));
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_GE(took, 0.3);
  EXPECT_LT(took, 2.0);
  EXPECT_EQ(tries, calls);
  EXPECT_GE(calls, 2);
  EXPECT_LE(calls, 40) << "about one try per 10 ms, not a busy loop";
}

TEST(CameraTimeout, AFrameThatComesLateWithinTheTimeoutIsRead) {
  const auto start = std::chrono::steady_clock::now();
  int tries = 0;
  auto late = [&] { return std::chrono::steady_clock::now() - start > std::chrono::milliseconds(150); };
  EXPECT_TRUE(io::read_with_timeout(late, 5.0, 10, &tries));
  EXPECT_GE(tries, 2);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 2.0);
  tries = 0;
  EXPECT_TRUE(io::read_with_timeout([] { return true; }, 0.0, 10, &tries)) << "one try even with no time";
  EXPECT_EQ(tries, 1);
  EXPECT_FALSE(io::read_with_timeout([] { return false; }, 0.0, 10, &tries));
  EXPECT_EQ(tries, 1);
}

TEST(CameraTimeout, ACameraThatCannotBeOpenedOrIsMisnamedIsRefusedByName) {
  auto message = [](const std::string& spec) {
    try {
      io::open_source(spec);
    } catch (const util::InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("camera:999").find("camera:999"), std::string::npos);
  EXPECT_NE(message("camera:x").find("is not camera:N"), std::string::npos);
  EXPECT_NE(message("camera:").find("is not camera:N"), std::string::npos);
}
