// The features cache (--features-cache): a cached run equals an uncached one, a run that
// stopped part way resumes with the frames it had, bad entries are extracted again and
// rewritten, entries of other parameters are not used, a failed write stops caching and
// nothing else, and a bad folder is refused by name.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "features/features_file.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/feature_cache.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"

using namespace wmscene;
using namespace wmscene::pipeline;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("wmscene_cache_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<std::string> write_frames(const fs::path& dir, int n) {
  cv::RNG rng(11);
  std::vector<std::string> files;
  for (int i = 0; i < n; ++i) {
    cv::Mat m(60, 80, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(256));
    char name[32];
    std::snprintf(name, sizeof name, "f%03d.png", i);
    files.push_back((dir / name).string());
    cv::imwrite(files.back(), m);
  }
  return files;
}

void expect_same_features(const FeatureCorpus& a, const FeatureCorpus& b) {
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t i = 0; i < a.frames.size(); ++i) {
    EXPECT_TRUE(a.frames[i].params == b.frames[i].params) << i;
    EXPECT_EQ(a.frames[i].set.hist_indptr, b.frames[i].set.hist_indptr) << i;
    EXPECT_EQ(a.frames[i].set.hist_indices, b.frames[i].set.hist_indices) << i;
    EXPECT_EQ(a.frames[i].set.hist_counts, b.frames[i].set.hist_counts) << i;
    EXPECT_EQ(a.frames[i].set.texture, b.frames[i].set.texture) << i;
    EXPECT_EQ(a.means[i], b.means[i]) << i;
    EXPECT_EQ(a.hashes[i], b.hashes[i]) << i;
  }
}

}  // namespace

TEST(FeatureCache, ACachedRunEqualsAnUncachedOneAndResumes) {
  const fs::path dir = temp_dir("resume"), cache = dir / "cache";
  const auto files = write_frames(dir, 4);
  features::FeatureParams p;
  const FeatureCorpus plain = extract_corpus(files, p, "scalar", io::OnBadImage::Fail);
  EXPECT_EQ(plain.cached, 0u);
  // A run that stopped after two frames left their entries ...
  const FeatureCorpus first = extract_corpus({files[0], files[1]}, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(first.cached, 0u);
  size_t entries = 0;
  for (const auto& e : fs::directory_iterator(cache)) entries += e.path().extension() == ".h5";
  EXPECT_EQ(entries, 2u);
  // ... and the next run takes them and extracts the other two.
  const FeatureCorpus resumed = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(resumed.cached, 2u);
  expect_same_features(plain, resumed);
  const FeatureCorpus again = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(again.cached, 4u);
  EXPECT_EQ(again.device, "cache");
  expect_same_features(plain, again);
  // A whole build through the cache gives the same model.
  BuildOptions o;
  o.images = dir.string();
  o.device = "scalar";
  o.cluster.min_cluster_size = 0.05;
  o.out = (dir / "a.h5").string();
  const model::Model a = build_model(o);
  o.features_cache = cache.string();
  o.out = (dir / "b.h5").string();
  const model::Model b = build_model(o);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.database->texture, b.database->texture);
  fs::remove_all(dir);
}

TEST(FeatureCache, BadEntriesAreExtractedAgainAndRewritten) {
  const fs::path dir = temp_dir("bad"), cache = dir / "cache";
  const auto files = write_frames(dir, 2);
  features::FeatureParams p;
  const FeatureCorpus plain = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  const FeatureCache c(cache.string(), p);
  const std::string entry = c.path_for(util::file_fingerprint(files[0]));
  ASSERT_TRUE(fs::exists(entry));
  {  // a truncated, corrupt entry
    std::ofstream(entry, std::ios::binary | std::ios::trunc) << "\x89HDF\r\n\x1a\n garbage";
  }
  const FeatureCorpus fixed = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(fixed.cached, 1u);
  expect_same_features(plain, fixed);
  EXPECT_NO_THROW(features::read_features_file(entry)) << "the entry was rewritten";
  // An entry of other parameters under this frame's name is not used.
  features::FeatureParams coarse = p;
  features::parse_bins("10x5x5", coarse);
  const FeatureCorpus other = extract_corpus({files[0]}, coarse, "scalar", io::OnBadImage::Fail);
  features::write_features_file(entry, other.frames[0], files[0]);
  const FeatureCorpus again = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(again.cached, 1u);
  expect_same_features(plain, again);
  // Other parameters have entries of their own.
  const FeatureCorpus coarse_run = extract_corpus(files, coarse, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(coarse_run.cached, 0u);
  EXPECT_EQ(extract_corpus(files, coarse, "scalar", io::OnBadImage::Fail, false, cache.string()).cached, 2u);
  fs::remove_all(dir);
}

TEST(FeatureCache, AFailedWriteIsNamedAndTheRunGoesOn) {
  const fs::path dir = temp_dir("write"), cache = dir / "cache";
  const auto files = write_frames(dir, 2);
  features::FeatureParams p;
  const FeatureCorpus plain = extract_corpus(files, p, "scalar", io::OnBadImage::Fail);
  // A folder where the first frame's entry would go: the write fails (as on a full disk),
  // whoever runs the test (permissions do not stop root).
  const FeatureCache c(cache.string(), p);
  fs::create_directories(c.path_for(util::file_fingerprint(files[0])));
  const FeatureCorpus run = extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, cache.string());
  EXPECT_EQ(run.cached, 0u);
  expect_same_features(plain, run);
  EXPECT_FALSE(fs::exists(c.path_for(util::file_fingerprint(files[1])))) << "writing stops after the first failure";
  fs::remove_all(dir);
}

TEST(FeatureCache, AFileInsteadOfAFolderIsRefusedByName) {
  const fs::path dir = temp_dir("refuse");
  const auto files = write_frames(dir, 1);
  const features::FeatureParams p;
  try {
    extract_corpus(files, p, "scalar", io::OnBadImage::Fail, false, files[0]);
    ADD_FAILURE() << "a file as the cache folder accepted";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--features-cache"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}
