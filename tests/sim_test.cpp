// Tests of the hallway simulator (src/sim): rendering, ground truth, presets and their layout.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "sim/classes.hpp"
#include "sim/hallway.hpp"
#include "sim/presets.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"

namespace fs = std::filesystem;
using namespace wmscene;
using sim::ClassId;

namespace {

const cv::Size kSmall{240, 160};

sim::RenderOptions small_options() {
  sim::RenderOptions o;
  o.size = kSmall;
  return o;
}

// A scratch folder removed at the end of the test.
struct TempDir {
  std::string path;
  explicit TempDir(const std::string& tag) {
    path = (fs::temp_directory_path() / ("wmscene_sim_" + tag + "_" + std::to_string(getpid())))
               .string();
    fs::remove_all(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

struct Row {
  std::map<std::string, std::string> v;
  int flag(const std::string& k) const { return std::stoi(v.at(k)); }
  double num(const std::string& k) const { return std::stod(v.at(k)); }
};

std::vector<Row> read_labels(const std::string& dir) {
  std::ifstream in(dir + "/labels.csv");
  EXPECT_TRUE(in.good()) << dir << "/labels.csv";
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "file,target,stripe_foreground,window_visible,ball_visible,stripe_visible,x,y,"
            "heading_deg,pitch_deg");
  std::vector<std::string> header;
  {
    std::istringstream h(line);
    for (std::string c; std::getline(h, c, ',');) header.push_back(c);
  }
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::istringstream r(line);
    Row row;
    for (size_t i = 0; i < header.size(); ++i) std::getline(r, row.v[header[i]], ',');
    rows.push_back(row);
  }
  return rows;
}

std::string stem(const std::string& file) { return file.substr(0, file.rfind('.')); }

// Reads a written frame's mask, checks it against the image size and the CSV flags.
sim::MaskStats check_frame(const std::string& dir, const Row& row) {
  const cv::Mat img = cv::imread(dir + "/" + row.v.at("file"), cv::IMREAD_UNCHANGED);
  const cv::Mat mask = cv::imread(dir + "/masks/" + stem(row.v.at("file")) + ".png",
                                  cv::IMREAD_UNCHANGED);
  EXPECT_FALSE(img.empty()) << row.v.at("file");
  EXPECT_EQ(img.type(), CV_8UC3);
  EXPECT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(img.size(), mask.size()) << row.v.at("file");
  const sim::MaskStats s = sim::mask_stats(mask);
  EXPECT_EQ(s.count(ClassId::Unknown), 0) << row.v.at("file");
  const sim::FrameLabels l = sim::frame_labels(s);
  EXPECT_EQ(row.flag("stripe_foreground"), int(l.stripe_foreground)) << row.v.at("file");
  EXPECT_EQ(row.flag("window_visible"), int(l.window_visible)) << row.v.at("file");
  EXPECT_EQ(row.flag("ball_visible"), int(l.ball_visible)) << row.v.at("file");
  EXPECT_EQ(row.flag("stripe_visible"), int(l.stripe_visible)) << row.v.at("file");
  return s;
}

bool same_mat(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         std::equal(a.datastart, a.dataend, b.datastart);
}

sim::Hallway hallway() { return sim::Hallway(sim::Hallway::Options{}); }

}  // namespace

TEST(SimClasses, IdsAndNamesAreFixed) {
  ASSERT_EQ(sim::class_names().size(), size_t(sim::kNumClasses));
  EXPECT_EQ(int(ClassId::BlackStripe), 1);
  EXPECT_EQ(int(ClassId::EndWall), 9);
  EXPECT_EQ(sim::class_name(ClassId::LightWindow), "LightWindow");
  EXPECT_EQ(sim::class_name(ClassId::GreenBall), "GreenBall");
  EXPECT_EQ(sim::class_name(ClassId::CeilingLight), "CeilingLight");
  EXPECT_THROW(sim::class_name(static_cast<ClassId>(10)), util::InputError);
}

TEST(SimRender, SameSeedSameBytesOtherSeedDiffers) {
  const auto hw = hallway();
  sim::CameraPose pose;
  pose.x = 6.0;
  const auto a = sim::render(hw, pose, small_options(), 11);
  const auto b = sim::render(hw, pose, small_options(), 11);
  const auto c = sim::render(hw, pose, small_options(), 12);
  EXPECT_TRUE(same_mat(a.image, b.image));
  EXPECT_TRUE(same_mat(a.mask, b.mask));
  EXPECT_FALSE(same_mat(a.image, c.image));  // lighting and noise change with the seed
  EXPECT_TRUE(same_mat(a.mask, c.mask));     // the geometry does not
  EXPECT_EQ(a.image.size(), kSmall);
  EXPECT_EQ(a.mask.size(), kSmall);
}

TEST(SimRender, ThreadCountDoesNotChangeBytes) {
  const auto hw = hallway();
  sim::CameraPose pose;
  pose.x = 20.5, pose.heading_deg = 170;
  const int before = cv::getNumThreads();
  cv::setNumThreads(1);
  const auto one = sim::render(hw, pose, small_options(), 5);
  cv::setNumThreads(4);
  const auto four = sim::render(hw, pose, small_options(), 5);
  cv::setNumThreads(before);
  EXPECT_TRUE(same_mat(one.image, four.image));
  EXPECT_TRUE(same_mat(one.mask, four.mask));
}

TEST(SimRender, MaskOnlyPathEqualsFullRender) {
  const auto hw = hallway().with_ball({true, 12.0, 0.3, 0.16});
  for (double x : {3.0, 9.5, 25.0}) {
    sim::CameraPose pose;
    pose.x = x, pose.y = -0.3, pose.heading_deg = x > 20 ? 190 : 8;
    EXPECT_TRUE(same_mat(sim::render_mask(hw, pose, small_options()),
                         sim::render(hw, pose, small_options(), 1).mask))
        << "x = " << x;
  }
}

// The stripe's rows in the centre column against the pinhole projection worked out by hand:
// camera level (pitch 0) on the centre line at height h, facing the stripe at distance d:
// floor point at distance z appears at row cy + f * h / z.
TEST(SimRender, StripeProjectsWherePinholeGeometrySays) {
  const auto hw = hallway();
  const auto span = hw.stripe_span(0);
  sim::RenderOptions o = small_options();
  sim::CameraPose pose;
  pose.y = 0.0, pose.heading_deg = 0.0, pose.pitch_deg = 0.0, pose.height = 0.9;
  const double f = (o.size.width / 2.0) / std::tan(o.hfov_deg * M_PI / 360.0);
  const double cy = o.size.height / 2.0;
  for (double d : {2.5, 3.0, 4.0}) {
    pose.x = span.first - d;
    const cv::Mat mask = sim::render_mask(hw, pose, o);
    const int col = o.size.width / 2;
    // The nearest stripe is the lowest run of stripe pixels (the next one lies further up).
    const auto is_stripe = [&](int r) {
      return mask.at<uint8_t>(r, col) == uint8_t(ClassId::BlackStripe);
    };
    int last = mask.rows - 1;
    while (last >= 0 && !is_stripe(last)) --last;
    int first = last;
    while (first > 0 && is_stripe(first - 1)) --first;
    const double near_row = cy + f * pose.height / d;                           // bottom edge
    const double far_row = cy + f * pose.height / (d + span.second - span.first);  // top edge
    ASSERT_GE(first, 0) << "d = " << d;
    EXPECT_NEAR(last + 1.0, near_row, 1.0) << "d = " << d;
    EXPECT_NEAR(double(first), far_row, 1.0) << "d = " << d;
  }
}

TEST(SimRender, StripeGrowsAsTheCameraApproaches) {
  const auto hw = hallway();
  const auto span = hw.stripe_span(1);
  int64_t previous = 0;
  for (double d : {8.0, 5.0, 3.5, 2.5}) {
    sim::CameraPose pose;
    pose.x = span.first - d, pose.y = 0.2, pose.heading_deg = 3, pose.pitch_deg = -8;
    const auto s = sim::mask_stats(sim::render_mask(hw, pose, small_options()));
    EXPECT_GT(s.count(ClassId::BlackStripe), previous) << "d = " << d;
    previous = s.count(ClassId::BlackStripe);
  }
  EXPECT_GT(previous, 0);
}

TEST(SimRender, BadInputNamesTheField) {
  auto o = sim::Hallway::Options{};
  o.stripes = {29.9};
  try {
    sim::Hallway h(o);
    FAIL() << "stripe outside the corridor accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Hallway.stripes"), std::string::npos);
  }
  sim::CameraPose pose;
  pose.y = 5.0;
  try {
    sim::render_mask(hallway(), pose, small_options());
    FAIL() << "camera outside the corridor accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("CameraPose.y"), std::string::npos);
  }
  EXPECT_EQ(sim::parse_size("320x200"), cv::Size(320, 200));
  EXPECT_THROW(sim::parse_size("320"), util::InputError);
  EXPECT_THROW(sim::parse_size("320x200x3"), util::InputError);
  EXPECT_THROW(sim::parse_size("8x8"), util::InputError);
}

TEST(SimPresets, UnknownPresetListsTheValidNames) {
  TempDir tmp("unknown");
  try {
    sim::write_preset("exp9", tmp.path, 1, kSmall);
    FAIL() << "unknown preset accepted";
  } catch (const util::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("--preset"), std::string::npos) << msg;
    for (const auto& n : sim::preset_names()) EXPECT_NE(msg.find(n), std::string::npos) << msg;
  }
}

TEST(SimPresets, PerceptsLayoutClassesAndDeterminism) {
  TempDir a("percepts_a"), b("percepts_b"), c("percepts_c");
  sim::write_preset("percepts", a.path, 3, kSmall);
  sim::write_preset("percepts", b.path, 3, kSmall);
  sim::write_preset("percepts", c.path, 4, kSmall);
  std::array<int64_t, sim::kNumClasses> seen{};
  size_t files = 0;
  for (const auto& [folder, n] : {std::pair<std::string, size_t>{"train", 20}, {"test", 9}}) {
    const std::string dir = a.path + "/" + folder;
    const auto rows = read_labels(dir);
    ASSERT_EQ(rows.size(), n) << folder;
    for (const auto& row : rows) {
      EXPECT_EQ(row.flag("target"), row.flag("stripe_foreground"));
      const auto s = check_frame(dir, row);
      for (int k = 0; k < sim::kNumClasses; ++k) seen[k] += s.pixels[k] > 0;
    }
  }
  for (int k = 1; k <= 6; ++k)
    EXPECT_GT(seen[k], 0) << sim::class_names()[k] << " is in no percepts frame";
  // Same seed: byte-identical files; another seed: other poses and pixels.
  for (const auto& entry : fs::recursive_directory_iterator(a.path)) {
    if (!entry.is_regular_file()) continue;
    const std::string rel = fs::relative(entry.path(), a.path).string();
    EXPECT_EQ(util::file_fingerprint(entry.path().string()),
              util::file_fingerprint(b.path + "/" + rel))
        << rel;
    ++files;
  }
  EXPECT_EQ(files, 2 * 29 + 2u);
  EXPECT_NE(util::file_fingerprint(a.path + "/train/labels.csv"),
            util::file_fingerprint(c.path + "/train/labels.csv"));
  EXPECT_NE(util::file_fingerprint(a.path + "/test/test_0003.jpg"),
            util::file_fingerprint(c.path + "/test/test_0003.jpg"));
}

TEST(SimPresets, Exp2TargetsShowTheStripeInTheForegroundOthersNoStripe) {
  TempDir tmp("exp2");
  sim::write_preset("exp2", tmp.path, 1, kSmall);
  const auto rows = read_labels(tmp.path);
  ASSERT_EQ(rows.size(), 80u);
  int targets = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto s = check_frame(tmp.path, rows[i]);
    const bool target = rows[i].flag("target");
    EXPECT_EQ(target, i % 2 == 0) << "interleaved order, frame " << i;
    targets += target;
    if (target) {
      EXPECT_GT(s.stripe_lower, 0) << rows[i].v.at("file");
      EXPECT_GE(double(s.stripe_lower), 0.02 * double(s.total)) << rows[i].v.at("file");
    } else {
      EXPECT_EQ(s.count(ClassId::BlackStripe), 0) << rows[i].v.at("file");
    }
    EXPECT_EQ(s.count(ClassId::GreenBall), 0);
  }
  EXPECT_EQ(targets, 40);
}

TEST(SimPresets, Exp3BallInExactly32TargetsAnd8NonTargets) {
  TempDir tmp("exp3");
  sim::write_preset("exp3", tmp.path, 2, kSmall);
  const auto rows = read_labels(tmp.path);
  ASSERT_EQ(rows.size(), 80u);
  int ball_t = 0, ball_n = 0, targets = 0;
  for (const auto& row : rows) {
    const auto s = check_frame(tmp.path, row);
    const bool ball = s.count(ClassId::GreenBall) > 0;
    if (row.flag("target")) {
      ++targets;
      ball_t += ball;
      EXPECT_GE(double(s.stripe_lower), 0.02 * double(s.total)) << row.v.at("file");
    } else {
      ball_n += ball;
      EXPECT_EQ(s.count(ClassId::BlackStripe), 0) << row.v.at("file");
    }
  }
  EXPECT_EQ(targets, 40);
  EXPECT_EQ(ball_t, 32);
  EXPECT_EQ(ball_n, 8);
}

TEST(SimPresets, Exp4TargetsShowStripeAndWindowNonTargetsAMix) {
  TempDir tmp("exp4");
  sim::write_preset("exp4", tmp.path, 1, kSmall);
  const auto rows = read_labels(tmp.path);
  ASSERT_EQ(rows.size(), 80u);
  int targets = 0, stripe_only = 0, window_only = 0, neither = 0;
  for (const auto& row : rows) {
    const auto s = check_frame(tmp.path, row);
    const bool stripe = s.count(ClassId::BlackStripe) > 0;
    const bool window = s.count(ClassId::LightWindow) > 0;
    if (row.flag("target")) {
      ++targets;
      EXPECT_TRUE(stripe && window) << row.v.at("file");
      EXPECT_LT(std::fabs(row.num("heading_deg")), 30.0) << "targets face the window end";
    } else {
      EXPECT_FALSE(stripe && window) << row.v.at("file");
      stripe_only += stripe && !window;
      window_only += window && !stripe;
      neither += !window && !stripe;
    }
  }
  EXPECT_EQ(targets, 40);
  EXPECT_GE(stripe_only, 10);
  EXPECT_GE(window_only, 10);
  EXPECT_GE(neither, 10);
}

TEST(SimPresets, DriveGoesToTheWindowEndAndBackWithAReadableVideo) {
  TempDir tmp("drive");
  const cv::Size size{160, 112};
  sim::write_preset("drive", tmp.path, 1, size);
  const auto rows = read_labels(tmp.path);
  ASSERT_EQ(rows.size(), 300u);
  double max_x = 0;
  int stripe_frames = 0;
  for (size_t i = 0; i < rows.size(); i += 7) {
    const auto s = check_frame(tmp.path, rows[i]);
    EXPECT_EQ(rows[i].flag("target"), rows[i].flag("stripe_foreground"));
    stripe_frames += s.count(ClassId::BlackStripe) > 0;
  }
  for (const auto& row : rows) max_x = std::max(max_x, row.num("x"));
  EXPECT_LT(rows.front().num("x"), 2.0);
  EXPECT_LT(rows.back().num("x"), 2.0);
  EXPECT_GT(max_x, 27.0);
  EXPECT_LT(std::fabs(rows.front().num("heading_deg")), 15.0);
  EXPECT_LT(std::fabs(rows.back().num("heading_deg") - 180.0), 15.0);
  EXPECT_GT(stripe_frames, 0);
  cv::VideoCapture video(tmp.path + "/drive.avi");
  ASSERT_TRUE(video.isOpened());
  cv::Mat frame;
  int n = 0;
  while (video.read(frame)) {
    EXPECT_EQ(frame.size(), size);
    ++n;
  }
  EXPECT_EQ(n, 300);
}

TEST(SimPresets, ContactSheetHasOneTilePerChosenFrame) {
  TempDir tmp("sheet");
  sim::write_preset("percepts", tmp.path, 1, kSmall);
  sim::ContactSheetOptions o;
  o.max_frames = 5, o.columns = 3, o.thumb = {60, 40};
  sim::write_contact_sheet(tmp.path, tmp.path + "/sheet.png", o);
  const cv::Mat sheet = cv::imread(tmp.path + "/sheet.png", cv::IMREAD_COLOR);
  EXPECT_EQ(sheet.cols, 3 * (60 + 4));
  EXPECT_EQ(sheet.rows, 2 * (2 * 40 + 4));
  EXPECT_THROW(sim::write_contact_sheet(tmp.path + "/nothing", tmp.path + "/x.png", o),
               util::InputError);
}
