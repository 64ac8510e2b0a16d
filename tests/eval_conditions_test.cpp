// Imaging conditions (eval/conditions.hpp): each transform against its definition on hand-made
// frames (gain, gamma, blur, seeded noise, warm tint), the parser's names, values and refusals,
// and a written set: the rows chosen, the labels carried, the frames transformed (a byte copy
// for none), a simulator mask carried along, and a missing frame refused by name with no
// labels.csv left behind; a set that would overwrite its own input CSV is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "eval/conditions.hpp"
#include "expect_input_error.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"

using namespace wmscene;
using namespace wmscene::eval;
namespace fs = std::filesystem;
using test_support::expect_input_error;

namespace {

cv::Mat ramp(int w, int h) {  // every pixel different: B = x, G = y, R = (x + y) / 2
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x), uchar(y), uchar((x + y) / 2));
  return m;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class ConditionSet : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("wmscene-conditions-" + std::to_string(getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "in" / "masks");
    // Three frames: a.png (with a mask), b.jpg, c.png; labels with a column holding a comma.
    cv::imwrite((dir_ / "in" / "a.png").string(), ramp(64, 48));
    cv::imwrite((dir_ / "in" / "b.jpg").string(), ramp(64, 48));
    cv::imwrite((dir_ / "in" / "c.png").string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(200, 100, 50)));
    cv::imwrite((dir_ / "in" / "masks" / "a.png").string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(3)));
    std::ofstream((dir_ / "in" / "labels.csv").string()) << "file,place,note\na.png,1,x\nb.jpg,0,\"p, q\"\nc.png,1,z\n";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string csv() const { return (dir_ / "in" / "labels.csv").string(); }
  fs::path dir_;
};

}  // namespace

TEST(Conditions, NamesAndValuesParse) {
  EXPECT_EQ(Condition::parse("none").kind, Condition::Kind::None);
  EXPECT_EQ(Condition::parse("dark").kind, Condition::Kind::Gain);
  EXPECT_DOUBLE_EQ(Condition::parse("dark").value, 0.5);
  EXPECT_DOUBLE_EQ(Condition::parse("dark3").value, 0.3);
  EXPECT_DOUBLE_EQ(Condition::parse("bright").value, 0.6);
  EXPECT_DOUBLE_EQ(Condition::parse("blur").value, 1.5);
  EXPECT_DOUBLE_EQ(Condition::parse("noise").value, 10.0);
  EXPECT_EQ(Condition::parse("warm").kind, Condition::Kind::Warm);
  const Condition g = Condition::parse("gain=1.25");
  EXPECT_EQ(g.kind, Condition::Kind::Gain);
  EXPECT_DOUBLE_EQ(g.value, 1.25);
  EXPECT_EQ(g.name, "gain=1.25");
  EXPECT_DOUBLE_EQ(Condition::parse("noise=100").value, 100.0);
  for (const auto& n : standard_conditions()) EXPECT_NO_THROW(Condition::parse(n)) << n;
  for (const char* bad : {"sepia", "", "gain", "gain=", "gain=0", "gain=-1", "gain=4.5", "gain=1x", "blur=nan",
                          "noise=101", "warm=2", "dark=0.5"})
    expect_input_error([&] { Condition::parse(bad); }, std::string("\"") + bad + "\"", bad);
  EXPECT_EQ(parse_rows("odd"), RowSelection::Odd);
  expect_input_error([] { parse_rows("first"); }, "first", "rows first");
}

TEST(Conditions, EachTransformFollowsItsDefinition) {
  const cv::Mat in = ramp(200, 150);
  const cv::Mat dark = apply_condition(in, Condition::parse("dark"), 1);
  const cv::Mat bright = apply_condition(in, Condition::parse("gamma=0.5"), 1);
  const cv::Mat loud = apply_condition(in, Condition::parse("gain=3"), 1);
  const cv::Mat warm = apply_condition(in, Condition::parse("warm"), 1);
  for (int y = 0; y < in.rows; y += 7)
    for (int x = 0; x < in.cols; x += 5) {
      const cv::Vec3b v = in.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        // The nearest grey level to the exact product (a tie either way: OpenCV scales in single
        // precision), saturated at 255, not wrapped.
        EXPECT_NEAR(dark.at<cv::Vec3b>(y, x)[c], v[c] * 0.5, 0.501) << x << "," << y;
        EXPECT_EQ(loud.at<cv::Vec3b>(y, x)[c], std::min(255, 3 * v[c]));
        EXPECT_NEAR(bright.at<cv::Vec3b>(y, x)[c], 255.0 * std::sqrt(v[c] / 255.0), 0.5);
      }
      EXPECT_NEAR(warm.at<cv::Vec3b>(y, x)[0], v[0] * 0.75, 0.501);
      EXPECT_EQ(warm.at<cv::Vec3b>(y, x)[1], v[1]);
      EXPECT_NEAR(warm.at<cv::Vec3b>(y, x)[2], std::min(255.0, v[2] * 1.1), 0.501);
    }
  // Blur: a flat frame stays flat; a white dot spreads to its neighbours, keeps (about) its
  // sum, and its peak falls to about 1 / (2 pi s^2) of it.
  const cv::Mat flat(40, 40, CV_8UC3, cv::Scalar(90, 90, 90));
  EXPECT_EQ(cv::norm(apply_condition(flat, Condition::parse("blur=2"), 1), flat, cv::NORM_INF), 0.0);
  cv::Mat dot(41, 41, CV_8UC3, cv::Scalar(0, 0, 0));
  dot.at<cv::Vec3b>(20, 20) = cv::Vec3b(255, 255, 255);
  const cv::Mat spread = apply_condition(dot, Condition::parse("blur=1.5"), 1);
  EXPECT_NEAR(cv::sum(spread)[0], 255.0, 255.0 * 0.05);
  EXPECT_NEAR(spread.at<cv::Vec3b>(20, 20)[0], 255.0 / (2 * M_PI * 1.5 * 1.5), 2.0);
  EXPECT_GT(spread.at<cv::Vec3b>(20, 21)[0], 0);
  // Noise: mean kept, standard deviation S, the same pixels for the same seed, others for
  // another seed.
  const cv::Mat grey(200, 200, CV_8UC3, cv::Scalar(128, 128, 128));
  const cv::Mat n1 = apply_condition(grey, Condition::parse("noise=10"), 7);
  cv::Scalar mean, sd;
  cv::meanStdDev(n1.reshape(1), mean, sd);
  EXPECT_NEAR(mean[0], 128.0, 0.3);
  EXPECT_NEAR(sd[0], 10.0, 0.3);
  EXPECT_EQ(cv::norm(n1, apply_condition(grey, Condition::parse("noise=10"), 7), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(n1, apply_condition(grey, Condition::parse("noise=10"), 8), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(apply_condition(in, Condition::parse("none"), 1), in, cv::NORM_INF), 0.0);
  expect_input_error([] { apply_condition(cv::Mat(4, 4, CV_8UC1), Condition::parse("dark"), 1); }, "apply_condition",
                     "grey frame");
}

TEST_F(ConditionSet, OddRowsDarkenedWithTheirLabelsAndMasks) {
  const auto r = write_condition_set(csv(), (dir_ / "out").string(), Condition::parse("dark"), RowSelection::Odd, 1);
  EXPECT_EQ(r.frames, 2u);
  EXPECT_EQ(r.labels_csv, (dir_ / "out" / "dark" / "labels.csv").string());
  const io::LabelTable t = io::read_labels(r.labels_csv);
  ASSERT_EQ(t.files, (std::vector<std::string>{"0001-a.png", "0003-c.png"}));
  EXPECT_EQ(t.columns, (std::vector<std::string>{"place", "note"}));
  EXPECT_EQ(t.cells[0], (std::vector<std::string>{"1", "x"}));
  EXPECT_EQ(t.cells[1], (std::vector<std::string>{"1", "z"}));
  const cv::Mat c = io::load_image(t.paths[1]);
  EXPECT_EQ(c.at<cv::Vec3b>(5, 5), cv::Vec3b(100, 50, 25));  // PNG in, PNG out: exact
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out" / "dark" / "masks" / "0001-a.png"));
  EXPECT_EQ(bytes_of(dir_ / "out" / "dark" / "masks" / "0001-a.png"), bytes_of(dir_ / "in" / "masks" / "a.png"));
  EXPECT_FALSE(fs::exists(dir_ / "out" / "dark" / "masks" / "0003-c.png"));  // c has no mask
}

TEST_F(ConditionSet, EvenRowsKeepQuotedCellsAndNoneCopiesTheBytes) {
  const auto r = write_condition_set(csv(), (dir_ / "out").string(), Condition::parse("none"), RowSelection::Even, 1);
  EXPECT_EQ(r.frames, 1u);
  const io::LabelTable t = io::read_labels(r.labels_csv);
  ASSERT_EQ(t.files, (std::vector<std::string>{"0002-b.jpg"}));
  EXPECT_EQ(t.cells[0], (std::vector<std::string>{"0", "p, q"}));
  EXPECT_EQ(bytes_of(t.paths[0]), bytes_of(dir_ / "in" / "b.jpg"));
  // A JPEG under a condition stays a JPEG.
  const auto all = write_condition_set(csv(), (dir_ / "out").string(), Condition::parse("blur"), RowSelection::All, 1);
  EXPECT_EQ(all.frames, 3u);
  EXPECT_EQ(io::read_image_header((dir_ / "out" / "blur" / "0002-b.jpg").string()).format, io::ImageFormat::Jpeg);
}

TEST_F(ConditionSet, AMissingFrameIsNamedAndLeavesNoLabels) {
  fs::remove(dir_ / "in" / "c.png");
  std::ofstream((dir_ / "in" / "c.png").string()) << "not an image";
  expect_input_error(
      [&] { write_condition_set(csv(), (dir_ / "out").string(), Condition::parse("dark"), RowSelection::All, 1); },
      "c.png", "corrupt frame");
  EXPECT_FALSE(fs::exists(dir_ / "out" / "dark" / "labels.csv"));
  fs::remove(dir_ / "in" / "c.png");
  expect_input_error(
      [&] { write_condition_set(csv(), (dir_ / "out").string(), Condition::parse("dark"), RowSelection::All, 1); },
      "c.png", "missing frame");
  EXPECT_FALSE(fs::exists(dir_ / "out" / "dark" / "labels.csv"));
}

TEST_F(ConditionSet, ASetThatWouldOverwriteItsInputIsRefused) {
  fs::create_directories(dir_ / "none");
  fs::copy_file(dir_ / "in" / "a.png", dir_ / "none" / "a.png");
  std::ofstream((dir_ / "none" / "labels.csv").string()) << "file,place\na.png,1\n";
  const std::string before = bytes_of(dir_ / "none" / "labels.csv");
  expect_input_error(
      [&] {
        write_condition_set((dir_ / "none" / "labels.csv").string(), dir_.string(), Condition::parse("none"),
                            RowSelection::All, 1);
      },
      "would overwrite", "output onto the input");
  EXPECT_EQ(bytes_of(dir_ / "none" / "labels.csv"), before);
}
