// Keyframes (build-model --keyframes): the rules' parsing, the change score against hand-made
// frames, the frames each rule keeps, bad images, and a build that learns from the kept frames.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/builder.hpp"
#include "pipeline/keyframes.hpp"
#include "util/error.hpp"

using namespace wmscene;
using namespace wmscene::pipeline;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("wmscene_keyframes_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Frame i: a flat grey of level[i] with a bright square whose position moves with i.
std::vector<std::string> write_frames(const fs::path& dir, const std::vector<int>& level) {
  std::vector<std::string> files;
  for (size_t i = 0; i < level.size(); ++i) {
    cv::Mat m(96, 128, CV_8UC3, cv::Scalar(level[i], level[i], level[i]));
    char name[32];
    std::snprintf(name, sizeof name, "f%03zu.png", i);
    files.push_back((dir / name).string());
    cv::imwrite(files.back(), m);
  }
  return files;
}

}  // namespace

TEST(Keyframes, ParseAndRefuseByName) {
  EXPECT_EQ(KeyframeSpec::parse("all").rule, "all");
  EXPECT_EQ(KeyframeSpec::parse("every:5").every, 5);
  EXPECT_DOUBLE_EQ(KeyframeSpec::parse("change:0.04").threshold, 0.04);
  EXPECT_EQ(KeyframeSpec::parse("change:0.04").str(), "change:0.04");
  EXPECT_EQ(KeyframeSpec::parse("every:7").str(), "every:7");
  for (const char* bad : {"", "some", "every:", "every:0", "every:-2", "every:2.5", "every:9999999", "change:0",
                          "change:1.5", "change:x", "change:0.1x", "change:nan", "stride:3"}) {
    try {
      KeyframeSpec::parse(bad);
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--keyframes"), std::string::npos) << e.what();
    }
  }
  BuildOptions o;
  o.images = "x";
  o.out = "y.h5";
  o.keyframes = "every:0";
  EXPECT_THROW(o.Check(), util::InputError);
}

TEST(Keyframes, ChangeScoreKnownValues) {
  const cv::Mat black(48, 64, CV_8UC3, cv::Scalar(0, 0, 0)), white(96, 128, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Mat grey(48, 64, CV_8UC1, cv::Scalar(51));
  EXPECT_DOUBLE_EQ(change_score(black, black), 0.0);
  EXPECT_NEAR(change_score(black, white), 1.0, 1e-12) << "any size: thumbnails";
  EXPECT_NEAR(change_score(black, grey), 0.2, 1e-12);
  cv::Mat half = black.clone();
  half(cv::Rect(0, 0, 32, 48)).setTo(cv::Scalar(255, 255, 255));
  EXPECT_NEAR(change_score(black, half), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(change_score(half, black), change_score(black, half));
}

TEST(Keyframes, EachRuleKeepsTheFramesItSays) {
  const fs::path dir = temp_dir("rules");
  // Levels: three near copies, a jump, two near copies, a jump back.
  const auto files = write_frames(dir, {100, 101, 102, 160, 161, 162, 100});
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("all")), files);
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("every:3")),
            (std::vector<std::string>{files[0], files[3], files[6]}));
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("every:100")), (std::vector<std::string>{files[0]}));
  // change:0.1 (25.5 grey levels): the first frame, the jump up, the jump back.
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("change:0.1")),
            (std::vector<std::string>{files[0], files[3], files[6]}));
  // change:0.005 (1.3 levels): every second near copy (scored against the last kept, not the previous frame).
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("change:0.005")),
            (std::vector<std::string>{files[0], files[2], files[3], files[5], files[6]}));
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("change:1")), (std::vector<std::string>{files[0]}));
  fs::remove_all(dir);
}

TEST(Keyframes, AnUnreadableFrameStopsOrIsSkipped) {
  const fs::path dir = temp_dir("bad");
  auto files = write_frames(dir, {10, 200, 10});
  { std::ofstream((dir / "broken.png").string()) << "not a png"; }
  files.insert(files.begin() + 1, (dir / "broken.png").string());
  try {
    select_keyframes(files, KeyframeSpec::parse("change:0.1"));
    ADD_FAILURE() << "a broken frame accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.png"), std::string::npos) << e.what();
  }
  EXPECT_EQ(select_keyframes(files, KeyframeSpec::parse("change:0.1"), io::OnBadImage::Skip),
            (std::vector<std::string>{files[0], files[2], files[3]}));
  fs::remove_all(dir);
}

TEST(Keyframes, BuildModelLearnsFromTheKeptFramesOnly) {
  const fs::path dir = temp_dir("build");
  cv::RNG rng(7);
  for (int i = 0; i < 6; ++i) {
    cv::Mat m(60, 80, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(256));
    char name[32];
    std::snprintf(name, sizeof name, "f%03d.png", i);
    cv::imwrite((dir / name).string(), m);
  }
  BuildOptions o;
  o.images = dir.string();
  o.out = (dir / "model.h5").string();
  o.keyframes = "every:2";
  o.device = "scalar";
  o.cluster.min_cluster_size = 0.05;
  BuildReport rep;
  const model::Model m = build_model(o, &rep);
  EXPECT_EQ(rep.images, 3u);
  ASSERT_EQ(m.provenance.files.size(), 3u);
  EXPECT_EQ(fs::path(m.provenance.files[1]).filename(), "f002.png");
  fs::remove_all(dir);
}
