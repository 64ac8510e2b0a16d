// build-model under mpiexec with two ranks (WMSCENE_MPI builds only; docs/scale.md): the ranks
// split the features through --features-cache and rank 0 writes the same model as one process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "model/model.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

std::string bin(const std::string& name) {
  const char* dir = std::getenv("WMSCENE_BIN");
  return (fs::path(dir ? dir : WMSCENE_BINARY_DIR "/bin") / name).string();
}

// Runs a shell command line; its exit status, with stdout and stderr in *out.
int run(const std::string& command, std::string* out) {
  const fs::path log = fs::temp_directory_path() / ("wmscene_mpi_" + std::to_string(::getpid()) + ".log");
  const int rc = std::system((command + " > " + log.string() + " 2>&1").c_str());
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  *out = s.str();
  fs::remove(log);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 255;
}

// OpenMPI's mpiexec as root and with two ranks on any number of cores.
std::string mpiexec() {
  return "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 " +
         std::string(WMSCENE_MPIEXEC) + " -n 2 ";
}

// Seven random frames (an odd count: the ranks' shares differ) in dir/frames.
void write_frames(const fs::path& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir / "frames");
  cv::RNG rng(3);
  for (int i = 0; i < 7; ++i) {
    cv::Mat m(90, 120, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(256));
    cv::imwrite((dir / "frames" / ("f" + std::to_string(i) + ".png")).string(), m);
  }
}

// The model files a and b hold the same features, labels and percepts.
void expect_same_model(const fs::path& a_file, const fs::path& b_file) {
  const model::Model a = model::load_model(a_file.string());
  const model::Model b = model::load_model(b_file.string());
  EXPECT_TRUE(a.params == b.params);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.frame_of, b.frame_of);
  EXPECT_EQ(a.database->hist_indices, b.database->hist_indices);
  EXPECT_EQ(a.database->hist_counts, b.database->hist_counts);
  EXPECT_EQ(a.database->texture, b.database->texture);
  ASSERT_EQ(a.percepts.size(), b.percepts.size());
  for (size_t i = 0; i < a.percepts.size(); ++i) {
    EXPECT_EQ(a.percepts[i].size, b.percepts[i].size) << i;
    EXPECT_EQ(a.percepts[i].frames, b.percepts[i].frames) << i;
    EXPECT_EQ(a.percepts[i].exemplar, b.percepts[i].exemplar) << i;
  }
}

}  // namespace

TEST(MpiBuild, TwoRanksWriteTheModelOfOneProcess) {
  const fs::path dir = fs::temp_directory_path() / ("wmscene_mpi_build_" + std::to_string(::getpid()));
  write_frames(dir);
  const std::string common = " --images " + (dir / "frames").string() + " --units windows --device scalar --min-cluster-size 0.05 --log-level quiet";
  std::string out;
  ASSERT_EQ(run(bin("build-model") + common + " --out " + (dir / "one.h5").string(), &out), 0) << out;
  ASSERT_EQ(run(mpiexec() + bin("build-model") + common + " --out " + (dir / "two.h5").string() +
                    " --features-cache " + (dir / "cache").string(), &out), 0)
      << out;
  size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir / "cache")) entries += e.path().extension() == ".h5";
  EXPECT_EQ(entries, 7u) << "every frame's features written by one of the ranks";
  expect_same_model(dir / "one.h5", dir / "two.h5");
  // Without a shared folder the ranks refuse, naming the option.
  EXPECT_NE(run(mpiexec() + bin("build-model") + common + " --out " + (dir / "three.h5").string(), &out), 0);
  EXPECT_NE(out.find("--features-cache"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "three.h5"));
  fs::remove_all(dir);
}

// --mst approx: the ranks also split the kNN graph's rows (percepts::KnnShare), rank 0 builds the
// tree from the gathered graph: the model of one process, and only rank 0 writes it.
TEST(MpiBuild, TwoRanksShareTheApproximateTreesGraphAndWriteTheModelOfOneProcess) {
  const fs::path dir = fs::temp_directory_path() / ("wmscene_mpi_knn_" + std::to_string(::getpid()));
  write_frames(dir);
  const std::string common = " --images " + (dir / "frames").string() +
                             " --units windows --device scalar --min-cluster-size 0.05 --mst approx --mst-k 5 --features-cache " +
                             (dir / "cache").string();
  std::string out;
  ASSERT_EQ(run(bin("build-model") + common + " --out " + (dir / "one.h5").string(), &out), 0) << out;
  ASSERT_NE(out.find("mst: approximate"), std::string::npos) << out;
  ASSERT_EQ(run(mpiexec() + bin("build-model") + common + " --out " + (dir / "two.h5").string(), &out), 0) << out;
  EXPECT_NE(out.find("its rows split over 2 processes"), std::string::npos) << out;
  EXPECT_EQ(out.find("model written to", out.find("model written to") + 1), std::string::npos)
      << "rank 0 alone writes the model:\n" << out;
  expect_same_model(dir / "one.h5", dir / "two.h5");
  fs::remove_all(dir);
}
