// Tests of the hallway simulator (src/sim): rendering, ground truth, presets and their layout.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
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
  // The door and the poster are the revisit preset's only: the other presets never show them.
  EXPECT_EQ(s.count(ClassId::Door), 0) << row.v.at("file");
  EXPECT_EQ(s.count(ClassId::Poster), 0) << row.v.at("file");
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
  EXPECT_EQ(int(ClassId::Door), 10);
  EXPECT_EQ(int(ClassId::Poster), 11);
  EXPECT_EQ(sim::class_name(ClassId::LightWindow), "LightWindow");
  EXPECT_EQ(sim::class_name(ClassId::GreenBall), "GreenBall");
  EXPECT_EQ(sim::class_name(ClassId::CeilingLight), "CeilingLight");
  EXPECT_EQ(sim::class_name(ClassId::Door), "Door");
  EXPECT_EQ(sim::class_name(ClassId::Poster), "Poster");
  EXPECT_THROW(sim::class_name(static_cast<ClassId>(12)), util::InputError);
  // Every class has its own display colour.
  for (int a = 0; a < sim::kNumClasses; ++a)
    for (int b = a + 1; b < sim::kNumClasses; ++b)
      EXPECT_NE(sim::class_color(ClassId(a)), sim::class_color(ClassId(b))) << a << " " << b;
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

// ---- optional landmarks and the revisit preset ------------------------------------------

namespace {

// The revisit preset's hallway (door and poster present), from its plan.
sim::Hallway revisit_hallway() { return sim::plan_preset("revisit", 1, {120, 80}).hallway; }

// Poses looking at the landmarks of h from a few metres, both directions.
std::vector<sim::CameraPose> landmark_views(const sim::Hallway& h) {
  std::vector<sim::CameraPose> out;
  for (double at : {h.options().door.x, h.options().poster.x})
    for (int dir : {1, -1}) {
      sim::CameraPose p;
      p.x = at - 3.0 * dir, p.heading_deg = dir > 0 ? 0 : 180;
      out.push_back(p);
    }
  return out;
}

}  // namespace

TEST(SimLandmarks, OffByDefaultAndOnlyOverWoodWhenOn) {
  const auto plain = hallway();
  const auto rv = revisit_hallway();
  EXPECT_FALSE(plain.options().door.present);
  EXPECT_FALSE(plain.options().poster.present);
  ASSERT_TRUE(rv.options().door.present && rv.options().poster.present);
  int64_t door = 0, poster = 0;
  for (const auto& pose : landmark_views(rv)) {
    const cv::Mat a = sim::render_mask(plain, pose, small_options());
    const cv::Mat b = sim::render_mask(rv, pose, small_options());
    const auto sa = sim::mask_stats(a), sb = sim::mask_stats(b);
    EXPECT_EQ(sa.count(ClassId::Door) + sa.count(ClassId::Poster), 0) << "x = " << pose.x;
    EXPECT_GT(sb.count(ClassId::Door) + sb.count(ClassId::Poster), 0) << "x = " << pose.x;
    door += sb.count(ClassId::Door), poster += sb.count(ClassId::Poster);
    // The landmarks replace wood panel pixels only; every other pixel is unchanged.
    for (int r = 0; r < a.rows; ++r)
      for (int c = 0; c < a.cols; ++c) {
        const int va = a.at<uint8_t>(r, c), vb = b.at<uint8_t>(r, c);
        if (va == vb) continue;
        ASSERT_EQ(va, int(ClassId::WoodPanel)) << r << "," << c;
        ASSERT_TRUE(vb == int(ClassId::Door) || vb == int(ClassId::Poster)) << r << "," << c;
      }
  }
  EXPECT_GT(door, 0);
  EXPECT_GT(poster, 0);
  // Landmark fields without present = true change nothing; with the landmarks out of view the
  // rendered bytes are those of the plain hallway.
  auto moved = sim::Hallway::Options{};
  moved.door.x = 3.0, moved.poster.x = 5.0, moved.poster.side = -1;
  sim::CameraPose pose;
  pose.x = 3.5;
  const auto ref = sim::render(plain, pose, small_options(), 9);
  EXPECT_TRUE(same_mat(ref.image, sim::render(sim::Hallway(moved), pose, small_options(), 9).image));
  pose.x = 25.0;  // door at 7 m and poster at 15 m behind the camera
  EXPECT_TRUE(same_mat(sim::render(plain, pose, small_options(), 9).image,
                       sim::render(rv, pose, small_options(), 9).image));
  // A render of a landmark view differs from the plain hallway's.
  const auto view = landmark_views(rv).front();
  EXPECT_FALSE(same_mat(sim::render(plain, view, small_options(), 9).image,
                        sim::render(rv, view, small_options(), 9).image));
}

TEST(SimLandmarks, BadLandmarkNamesTheField) {
  auto o = sim::Hallway::Options{};
  o.door.present = true;
  o.door.x = 0.2;  // sticks out of the wall at the dark end
  try {
    sim::Hallway h(o);
    FAIL() << "door outside its wall accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Hallway.door"), std::string::npos) << e.what();
  }
  o = sim::Hallway::Options{};
  o.poster.present = true;
  o.poster.side = 0;
  EXPECT_THROW(sim::Hallway{o}, util::InputError);
  o.poster.side = -1;
  o.door.present = true;
  o.door.side = -1;
  o.door.x = o.poster.x;  // overlaps the poster
  EXPECT_THROW(sim::Hallway{o}, util::InputError);
  EXPECT_THROW(sim::landmark_position(hallway(), ClassId::Door), util::InputError);
  EXPECT_THROW(sim::landmark_position(hallway(), ClassId::WoodPanel), util::InputError);
}

namespace {

// One CSV file as a header and rows of cells.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  size_t col(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    EXPECT_NE(it, header.end()) << name;
    return size_t(it - header.begin());
  }
};

Csv read_csv(const std::string& path) {
  Csv csv;
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::istringstream r(line);
    for (std::string c; std::getline(r, c, ',');) cells.push_back(c);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    if (first) csv.header = cells, first = false;
    else csv.rows.push_back(cells);
  }
  return csv;
}

// Writes the revisit preset once per (seed, size) for all the tests below.
class SimRevisit : public ::testing::Test {
 protected:
  static std::map<std::string, std::string>* dirs_;
  static std::string dir(uint64_t seed, cv::Size size, const std::string& copy = "") {
    const std::string key = std::to_string(seed) + "_" + std::to_string(size.width) + "x" +
                            std::to_string(size.height) + copy;
    if (!dirs_) dirs_ = new std::map<std::string, std::string>;
    auto it = dirs_->find(key);
    if (it != dirs_->end()) return it->second;
    const std::string path = (fs::temp_directory_path() /
                              ("wmscene_sim_revisit_" + key + "_" + std::to_string(getpid())))
                                 .string();
    fs::remove_all(path);
    sim::write_preset("revisit", path, seed, size);
    (*dirs_)[key] = path;
    return path;
  }
  static void TearDownTestSuite() {
    if (!dirs_) return;
    for (const auto& [k, path] : *dirs_) fs::remove_all(path);
    delete dirs_;
    dirs_ = nullptr;
  }
};
std::map<std::string, std::string>* SimRevisit::dirs_ = nullptr;

const char* const kPasses[] = {"pass1", "pass2"};

}  // namespace

TEST_F(SimRevisit, LayoutAndColumns) {
  const std::string root = dir(1, kSmall);
  std::vector<std::string> expected = {"file"};
  for (const auto& r : sim::revisit_places()) expected.push_back(r.name);
  expected.push_back("margin");
  ASSERT_GE(sim::revisit_places().size(), 2u);
  EXPECT_EQ(expected, (std::vector<std::string>{"file", "door", "poster", "window_end", "margin"}));
  for (const char* pass : kPasses) {
    const std::string d = root + "/" + pass;
    const Csv labels = read_csv(d + "/labels.csv"), poses = read_csv(d + "/poses.csv");
    EXPECT_EQ(labels.header, expected) << pass;
    ASSERT_EQ(labels.rows.size(), 40u) << pass;
    ASSERT_EQ(poses.rows.size(), 40u) << pass;
    ASSERT_GE(poses.header.size(), 6u);
    EXPECT_EQ(std::vector<std::string>(poses.header.begin(), poses.header.begin() + 3),
              (std::vector<std::string>{"file", "x", "y"}));
    poses.col("heading_deg"), poses.col("pitch_deg");
    size_t files = 0;
    for (const auto& e : fs::directory_iterator(d)) files += e.path().extension() == ".jpg";
    EXPECT_EQ(files, 40u) << pass;
    for (size_t i = 0; i < labels.rows.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "%s_%04zu.jpg", pass, i);
      ASSERT_EQ(labels.rows[i].size(), expected.size());
      EXPECT_EQ(labels.rows[i][0], name);
      EXPECT_EQ(poses.rows[i][0], name);
      for (size_t c = 1; c < expected.size(); ++c)
        EXPECT_TRUE(labels.rows[i][c] == "0" || labels.rows[i][c] == "1") << name;
      EXPECT_TRUE(fs::exists(d + "/masks/" + stem(name) + ".png")) << name;
    }
  }
}

// Each place has at least 3 scored targets and 3 scored non-targets in each pass, and the
// labels follow from the written masks and poses by the documented rule.
TEST_F(SimRevisit, PlacesHaveTargetsAndAgreeWithTheMasks) {
  const auto hw = revisit_hallway();
  const auto& rules = sim::revisit_places();
  for (uint64_t seed : {1, 2}) {
    const std::string root = dir(seed, kSmall);
    for (const char* pass : kPasses) {
      const std::string d = root + "/" + pass;
      const Csv labels = read_csv(d + "/labels.csv"), poses = read_csv(d + "/poses.csv");
      ASSERT_EQ(labels.rows.size(), poses.rows.size());
      std::vector<int> targets(rules.size(), 0), others(rules.size(), 0);
      for (size_t i = 0; i < labels.rows.size(); ++i) {
        const auto& lab = labels.rows[i];
        const auto& pose = poses.rows[i];
        const cv::Mat mask = cv::imread(d + "/masks/" + stem(lab[0]) + ".png", cv::IMREAD_UNCHANGED);
        ASSERT_EQ(mask.size(), kSmall) << lab[0];
        const auto s = sim::mask_stats(mask);
        const double x = std::stod(pose[poses.col("x")]), y = std::stod(pose[poses.col("y")]);
        bool margin = false;
        std::vector<bool> target(rules.size());
        for (size_t p = 0; p < rules.size(); ++p) {
          const auto& r = rules[p];
          double lx = hw.options().length, ly = 0;  // the window
          if (r.landmark == ClassId::Door)
            lx = hw.options().door.x, ly = hw.options().door.side * hw.options().width / 2;
          if (r.landmark == ClassId::Poster)
            lx = hw.options().poster.x, ly = hw.options().poster.side * hw.options().width / 2;
          const double share = double(s.count(r.landmark)) / double(s.total);
          const double dist = std::hypot(x - lx, y - ly);
          target[p] = share >= r.target_share && dist <= r.max_distance;
          const bool nearly = share >= r.margin_share && dist <= r.max_distance + r.margin_distance;
          margin = margin || (!target[p] && (nearly || (share > 0 && dist <= r.max_distance)));
          EXPECT_NEAR(std::stod(pose[poses.col(r.name + "_share")]), share, 1e-5) << lab[0];
          EXPECT_EQ(lab[1 + p], target[p] ? "1" : "0") << lab[0] << " " << r.name;
        }
        EXPECT_EQ(lab.back(), margin ? "1" : "0") << lab[0];
        if (margin) continue;
        for (size_t p = 0; p < rules.size(); ++p) ++(target[p] ? targets[p] : others[p]);
      }
      for (size_t p = 0; p < rules.size(); ++p) {
        EXPECT_GE(targets[p], 3) << "seed " << seed << " " << pass << " " << rules[p].name;
        EXPECT_GE(others[p], 3) << "seed " << seed << " " << pass << " " << rules[p].name;
        EXPECT_LE(targets[p], 16) << "seed " << seed << " " << pass << " " << rules[p].name;
      }
    }
  }
}

// Pass 2 revisits the route with other poses, other light and the ball elsewhere.
TEST_F(SimRevisit, SecondPassDiffersFromTheFirst) {
  const std::string root = dir(1, kSmall);
  const Csv p1 = read_csv(root + "/pass1/poses.csv"), p2 = read_csv(root + "/pass2/poses.csv");
  ASSERT_EQ(p1.rows.size(), 40u);
  ASSERT_EQ(p2.rows.size(), 40u);
  const auto num = [](const Csv& c, size_t i, const std::string& k) { return std::stod(c.rows[i][c.col(k)]); };
  double heading_dev2 = 0, heading_dev1 = 0;
  for (size_t i = 0; i < 40; ++i) {
    const bool out = i < 20;  // towards the window end
    EXPECT_LE(std::fabs(num(p1, i, "y")), 0.1) << i;
    // Pass 2 keeps 0.2-0.4 m to the robot's right: y < 0 going out, y > 0 coming back.
    const double y2 = num(p2, i, "y") * (out ? -1 : 1);
    EXPECT_GE(y2, 0.2) << i;
    EXPECT_LE(y2, 0.45) << i;
    // Half a step further along the drive than the same frame of pass 1.
    EXPECT_GE(std::fabs(num(p2, i, "x") - num(p1, i, "x")), 0.3) << i;
    const double nominal = out ? 0.0 : 180.0;
    heading_dev1 += std::fabs(num(p1, i, "heading_deg") - nominal) / 40;
    heading_dev2 += std::fabs(num(p2, i, "heading_deg") - nominal) / 40;
    EXPECT_LE(std::fabs(num(p2, i, "heading_deg") - nominal), 8.0) << i;
  }
  EXPECT_GT(heading_dev2, heading_dev1);
  EXPECT_GT(heading_dev2, 1.0);
  // The ball lies elsewhere (other wall, several metres apart).
  EXPECT_GT(std::fabs(num(p1, 0, "ball_x") - num(p2, 0, "ball_x")), 3.0);
  EXPECT_LT(num(p1, 0, "ball_y") * num(p2, 0, "ball_y"), 0.0);
  // Darker exposure, and darker images on average.
  EXPECT_LT(num(p2, 0, "gain"), num(p1, 0, "gain"));
  double mean[2] = {0, 0};
  for (int k = 0; k < 2; ++k)
    for (int i = 0; i < 40; i += 3) {
      char name[64];
      std::snprintf(name, sizeof name, "/%s/%s_%04d.jpg", kPasses[k], kPasses[k], i);
      mean[k] += cv::mean(cv::imread(root + name))[1];
    }
  EXPECT_LT(mean[1], 0.9 * mean[0]);
}

TEST_F(SimRevisit, DeterministicPerSeed) {
  const cv::Size size{120, 80};
  const std::string a = dir(5, size), b = dir(5, size, "_copy"), c = dir(6, size);
  for (const char* rel : {"/pass1/labels.csv", "/pass2/poses.csv", "/pass1/pass1_0007.jpg",
                          "/pass2/pass2_0031.jpg", "/pass2/masks/pass2_0012.png"})
    EXPECT_EQ(util::file_fingerprint(a + rel), util::file_fingerprint(b + rel)) << rel;
  EXPECT_NE(util::file_fingerprint(a + "/pass1/poses.csv"), util::file_fingerprint(c + "/pass1/poses.csv"));
  EXPECT_NE(util::file_fingerprint(a + "/pass2/pass2_0031.jpg"),
            util::file_fingerprint(c + "/pass2/pass2_0031.jpg"));
}

TEST_F(SimRevisit, ContactSheetShowsBothPasses) {
  const std::string root = dir(1, kSmall);
  const std::string png = root + "/sheet.png";
  sim::ContactSheetOptions o;
  o.max_frames = 4, o.columns = 4, o.thumb = {60, 40}, o.masks = false;
  sim::write_contact_sheet(root, png, o);
  const cv::Mat sheet = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_EQ(sheet.cols, 4 * (60 + 4));
  ASSERT_EQ(sheet.rows, 40 + 4);
  // The first tile is pass 1's first frame, the last tile pass 2's last frame (compared above
  // the caption).
  const auto tile_diff = [&](int k, const std::string& file) {
    cv::Mat t;
    cv::resize(cv::imread(root + file, cv::IMREAD_COLOR), t, o.thumb, 0, 0, cv::INTER_AREA);
    const cv::Rect top(0, 0, 60, 24);
    return cv::norm(sheet(cv::Rect(2 + k * 64, 2, 60, 40))(top), t(top), cv::NORM_L1) / (60 * 24 * 3);
  };
  EXPECT_LT(tile_diff(0, "/pass1/pass1_0000.jpg"), 1.0);
  EXPECT_GT(tile_diff(0, "/pass2/pass2_0039.jpg"), 5.0);
  EXPECT_LT(tile_diff(3, "/pass2/pass2_0039.jpg"), 1.0);
  EXPECT_GT(tile_diff(3, "/pass1/pass1_0000.jpg"), 5.0);
}

// ---- the revisit preset's second pass, one change at a time (--revisit-changes) ----------
namespace {
// Pass 2 of the revisit plan (120x80: planning only, nothing rendered).
std::pair<std::vector<sim::PresetFrame>, std::vector<sim::PresetFrame>> revisit_passes(
    const std::string& changes) {
  const auto plan = sim::plan_preset("revisit", 1, {120, 80},
                                     sim::RevisitChanges::parse(changes, "--revisit-changes"));
  EXPECT_EQ(plan.sets.size(), 2u);
  return {plan.sets.at(0).frames, plan.sets.at(1).frames};
}
bool changed_light(const sim::PresetFrame& f) {
  return f.gain < 0.85 && f.render && f.render->noise_sigma > 4.0 && f.render->tint[0] < 0.95;
}
bool changed_pose(const std::vector<sim::PresetFrame>& p1, const std::vector<sim::PresetFrame>& p2) {
  int moved = 0;
  for (size_t i = 0; i < p2.size(); ++i)
    moved += std::fabs(p2[i].pose.y) >= 0.2 && std::fabs(p2[i].pose.x - p1[i].pose.x) >= 0.3;
  return moved == int(p2.size());
}
}  // namespace

TEST(SimRevisitChanges, EachChangeAloneChangesOnlyItsPart) {
  for (const std::string c : {"all", "none", "light", "pose", "ball", "light,ball"}) {
    SCOPED_TRACE(c);
    const auto [p1, p2] = revisit_passes(c);
    ASSERT_EQ(p1.size(), 40u);
    ASSERT_EQ(p2.size(), 40u);
    const bool light = c == "all" || c.find("light") != std::string::npos;
    const bool pose = c == "all" || c.find("pose") != std::string::npos;
    const bool ball = c == "all" || c.find("ball") != std::string::npos;
    for (const auto& f : p1) EXPECT_FALSE(changed_light(f));
    for (const auto& f : p2) EXPECT_EQ(changed_light(f), light) << f.stem;
    EXPECT_EQ(changed_pose(p1, p2), pose);
    if (!pose)
      for (size_t i = 0; i < p2.size(); ++i) {
        // Pass 1's rule: the same stations (+-0.15 m each), within 0.05 m of the centre line.
        EXPECT_LE(std::fabs(p2[i].pose.x - p1[i].pose.x), 0.31) << i;
        EXPECT_LE(std::fabs(p2[i].pose.y), 0.06) << i;
      }
    EXPECT_EQ(p1[0].ball.y * p2[0].ball.y < 0, ball);
  }
}

TEST(SimRevisitChanges, DefaultIsEveryChangeAndOtherPresetsRefuseIt) {
  const auto def = sim::plan_preset("revisit", 1, {120, 80});
  const auto all = sim::plan_preset("revisit", 1, {120, 80}, sim::RevisitChanges::parse("all", "x"));
  ASSERT_EQ(def.sets.size(), all.sets.size());
  for (size_t s = 0; s < def.sets.size(); ++s)
    for (size_t i = 0; i < def.sets[s].frames.size(); ++i) {
      EXPECT_EQ(def.sets[s].frames[i].pose.x, all.sets[s].frames[i].pose.x);
      EXPECT_EQ(def.sets[s].frames[i].seed, all.sets[s].frames[i].seed);
    }
  EXPECT_THROW(sim::plan_preset("exp2", 1, {120, 80}, sim::RevisitChanges::parse("none", "x")),
               util::InputError);
  EXPECT_NO_THROW(sim::plan_preset("exp2", 1, {120, 80}, sim::RevisitChanges{}));
}

TEST(SimRevisitChanges, ParseNamesWhatIsWrong) {
  EXPECT_EQ(sim::RevisitChanges::parse("all", "w").str(), "all");
  EXPECT_EQ(sim::RevisitChanges::parse("none", "w").str(), "none");
  EXPECT_EQ(sim::RevisitChanges::parse("ball,light", "w").str(), "light,ball");
  EXPECT_EQ(sim::RevisitChanges::parse("light,pose,ball", "w").str(), "all");
  const auto p = sim::RevisitChanges::parse("pose", "w");
  EXPECT_TRUE(p.pose);
  EXPECT_FALSE(p.light || p.ball);
  for (const char* bad : {"", "dark", "light,", ",light", "light,light", "Light"}) {
    try {
      sim::RevisitChanges::parse(bad, "--revisit-changes");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--revisit-changes"), std::string::npos) << e.what();
    }
  }
}
