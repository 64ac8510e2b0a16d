// build-model's --percept-rows distinct (pipeline::learn_percepts with percepts/distinct.hpp):
// on frames of one noisy wall where two frames also see a red board, the percepts label only
// distinctive rows, the board gets a percept, the wall none; with "all" the wall has one.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "percepts/distinct.hpp"
#include "pipeline/builder.hpp"
#include "util/error.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

std::vector<std::string> write_frames(const fs::path& dir) {
  std::vector<std::string> files;
  cv::RNG rng(5);
  for (int i = 0; i < 8; ++i) {
    cv::Mat m(90, 120, CV_8UC3, cv::Scalar(150, 160, 170));  // the wall every frame sees
    cv::Mat noise(m.size(), CV_8UC3);
    rng.fill(noise, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(40));
    m += noise;
    if (i == 2 || i == 3) cv::rectangle(m, cv::Rect(30 + 5 * i, 20, 50, 45), cv::Scalar(30, 30, 200), cv::FILLED);
    files.push_back((dir / ("f" + std::to_string(i) + ".png")).string());
    cv::imwrite(files.back(), m);
  }
  return files;
}

// The frames above in a fresh folder, their features (scalar) and the build options of both
// tests; the folder is removed when the scene goes.
struct BoardScene {
  fs::path dir;
  std::vector<std::string> files;
  pipeline::BuildOptions o;
  pipeline::FeatureCorpus corpus;
  std::vector<size_t> use;
  explicit BoardScene(const std::string& name)
      : dir(fs::temp_directory_path() / ("wmscene_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    files = write_frames(dir);
    o.params.window = 15;
    o.params.shift = 10;
    o.params.gabor_set = 0;
    o.cluster.min_cluster_size = 0.02;
    o.threads = 2;
    corpus = pipeline::extract_corpus(files, o.params, "scalar", io::OnBadImage::Fail);
    for (size_t i = 0; i < files.size(); ++i) use.push_back(i);
  }
  ~BoardScene() { fs::remove_all(dir); }
};

}  // namespace

TEST(PerceptRowsDistinct, OnlyDistinctiveRowsGetPerceptsAndTheBoardIsOne) {
  BoardScene sc("distinct");
  auto& o = sc.o;
  const auto& files = sc.files;
  const auto& corpus = sc.corpus;
  const auto& use = sc.use;

  const model::Model all = pipeline::learn_percepts(corpus, use, o);
  o.percept_rows = "distinct";
  const model::Model dis = pipeline::learn_percepts(corpus, use, o);
  ASSERT_EQ(dis.labels.size(), all.labels.size());

  const auto counts = percepts::matching_frames(*dis.database, dis.frame_of, o.distinct);
  const int32_t limit = percepts::distinct_limit(files.size(), o.distinct.max_df);
  size_t labelled_board = 0, labelled_elsewhere = 0, wall_labelled_all = 0;
  for (size_t r = 0; r < dis.labels.size(); ++r) {
    if (dis.labels[r] > 0) {
      EXPECT_GE(counts[r], 1) << r;
      EXPECT_LE(counts[r], limit) << r;
    }
    const bool board_frame = dis.frame_of[r] == 2 || dis.frame_of[r] == 3;
    if (dis.labels[r] > 0) ++(board_frame ? labelled_board : labelled_elsewhere);
    if (!board_frame && all.labels[r] > 0) ++wall_labelled_all;
  }
  EXPECT_GT(dis.percepts.size(), 0u);
  EXPECT_GT(labelled_board, 10u);       // the board's windows (about 12 a frame) have a percept
  EXPECT_EQ(labelled_elsewhere, 0u);    // the noisy wall: matched by every frame about equally
  EXPECT_GT(wall_labelled_all, 100u);   // with every row clustered the wall is a percept
}

// --min-persistence reaches the model: the board's percepts seen in both of its two consecutive
// frames keep their chunks, those seen in one lose them; a value outside [0, 1] is refused by name.
TEST(PerceptRowsDistinct, MinPersistenceReachesTheModelAndKeepsTheBoardsRun) {
  BoardScene sc("persist");
  auto& o = sc.o;
  o.percept_rows = "distinct";
  o.min_persistence = 0.9;
  const model::Model m = pipeline::learn_percepts(sc.corpus, sc.use, o);
  EXPECT_EQ(m.assignment.min_persistence, 0.9);
  ASSERT_GT(m.percepts.size(), 0u);
  // Every percept lies on the board's two frames; those in both form a run (persistence 1,
  // offered), those in one of them have no neighbour (0, no chunk).
  size_t both = 0, one = 0;
  for (const auto& p : m.percepts) {
    for (int32_t f : p.frames) EXPECT_TRUE(f == 2 || f == 3) << p.name;
    const bool run = p.frames == std::vector<int32_t>{2, 3};
    ++(run ? both : one);
    EXPECT_DOUBLE_EQ(m.persistence(p.id), run ? 1.0 : 0.0) << p.name;
    EXPECT_EQ(m.offered(p.id), run) << p.name;
  }
  EXPECT_GT(both, 0u);
  EXPECT_GT(one, 0u);
  o.images = "frames";
  o.out = "model.h5";
  EXPECT_NO_THROW(o.Check());
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    o.min_persistence = bad;
    try {
      o.Check();
      ADD_FAILURE() << "accepted " << bad;
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--min-persistence"), std::string::npos) << e.what();
    }
  }
}
