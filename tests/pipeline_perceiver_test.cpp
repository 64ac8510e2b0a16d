// The perceiver's gate and document-frequency filter (docs/percepts.md "the gate", "document
// frequency") on a model made from real features of random images.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <set>

#include <opencv2/core.hpp>

#include "features/distance.hpp"
#include "features/extract.hpp"
#include "index/search_tree.hpp"
#include "model/model.hpp"
#include "pipeline/perceiver.hpp"

using namespace wmscene;

namespace {

cv::Mat random_image(int seed) {
  cv::Mat img(90, 120, CV_8UC3);
  cv::theRNG().state = static_cast<uint64_t>(seed);
  cv::randu(img, 0, 255);
  return img;
}

features::FeatureParams params() {
  features::FeatureParams p;
  p.window = 15;
  p.shift = 10;
  return p;
}

// The windows of one random image, in three percepts by row (r % 3 + 1), from two frames
// (even rows frame 0, odd rows frame 1): percept 1 in frame 0 only, the others in both.
model::Model model_of(const features::FrameFeatures& f) {
  model::Model m;
  m.params = f.params;
  m.database = std::make_shared<features::FeatureSet>(f.set);
  for (size_t r = 0; r < f.set.rows(); ++r) {
    m.labels.push_back(static_cast<int32_t>(r % 3 + 1));
    m.frame_of.push_back(static_cast<int32_t>(r % 2));
  }
  for (int id = 1; id <= 3; ++id) {
    model::Percept q;
    q.id = id;
    q.name = "percept_0" + std::to_string(id);
    q.size = static_cast<int64_t>(f.set.rows() / 3);
    q.frames = id == 1 ? std::vector<int32_t>{0} : std::vector<int32_t>{0, 1};
    m.percepts.push_back(q);
  }
  m.provenance.files = {"a.png", "b.png"};
  m.provenance.hashes = {"0", "1"};
  m.tree_options.leaf_size = 8;
  m.tree = index::SearchTree(m.database, std::vector<int>(m.labels.begin(), m.labels.end()), m.tree_options).arrays();
  model::validate_model(m, "test model");
  return m;
}

// The paper's chunks (every blob), which the cases below count; the defaults (the 3 blobs of
// largest area x idf) are PerceiverDefaults.TheThreeBlobsOfLargestAreaTimesIdf's.
pipeline::PerceiveOptions scalar() {
  pipeline::PerceiveOptions o;
  o.device = "scalar";
  o.blobs.merge_percepts = false;
  o.max_chunks = 0;
  return o;
}

}  // namespace

// A window equal to a training row takes that row's percept whatever the gate (its distance is
// 0, also when the tree's pure-leaf shortcut would answer with a centre); a window of another
// image, farther than the gate from every row, stays unassigned.
TEST(PerceiverGate, EqualRowsTakeTheirPerceptFarWindowsStayUnassigned) {
  const features::FrameFeatures train = features::extract_scalar(random_image(3), params());
  const features::FrameFeatures other = features::extract_scalar(random_image(4), params());
  model::Model m = model_of(train);
  // The smallest distance from a window of the other image to any training row.
  double nearest = INFINITY;
  for (size_t q = 0; q < other.set.rows(); ++q)
    for (size_t r = 0; r < train.set.rows(); ++r) nearest = std::min(nearest, features::distance(other.set, q, train.set, r));
  ASSERT_GT(nearest, 0.0);
  for (const double gate : {double(INFINITY), nearest * 0.5, 0.0}) {
    m.assignment.gate_distance = gate;
    const pipeline::Perceiver perceiver(m, scalar());
    const pipeline::Perception same = perceiver.perceive_features(train, "train");
    ASSERT_EQ(same.labels.labels.size(), m.labels.size());
    for (size_t r = 0; r < m.labels.size(); ++r) EXPECT_EQ(same.labels.labels[r], m.labels[r]) << "gate " << gate << " row " << r;
    const pipeline::Perception far = perceiver.perceive_features(other, "other");
    size_t assigned = 0;
    for (int32_t l : far.labels.labels) assigned += l != 0;
    if (std::isinf(gate)) {
      EXPECT_EQ(assigned, other.set.rows());
    }
    else EXPECT_EQ(assigned, 0u) << "gate " << gate;
  }
}

// Percept 1 is in half the training frames, percepts 2 and 3 in all: with max_df 0.5 only
// percept 1 gives chunks, while every window keeps its label.
TEST(PerceiverDocumentFrequency, UbiquitousPerceptsLabelButGiveNoChunk) {
  const features::FrameFeatures train = features::extract_scalar(random_image(3), params());
  model::Model m = model_of(train);
  EXPECT_DOUBLE_EQ(m.document_frequency(1), 0.5);
  EXPECT_DOUBLE_EQ(m.document_frequency(2), 1.0);
  EXPECT_DOUBLE_EQ(m.document_frequency(0), 0.0);
  const std::vector<double> idf = m.idf_weights();  // log(2 frames / frames with the percept)
  ASSERT_EQ(idf.size(), 3u);
  EXPECT_DOUBLE_EQ(idf[0], std::log(2.0));
  EXPECT_DOUBLE_EQ(idf[1], 0.0);
  EXPECT_DOUBLE_EQ(idf[2], 0.0);
  std::set<int> all, offered;
  for (const auto& c : pipeline::Perceiver(m, scalar()).perceive_features(train, "train").chunks) all.insert(c.percept);
  EXPECT_EQ(all, (std::set<int>{1, 2, 3}));
  m.assignment.max_df = 0.5;
  EXPECT_TRUE(m.offered(1));
  EXPECT_FALSE(m.offered(2));
  const pipeline::Perception p = pipeline::Perceiver(m, scalar()).perceive_features(train, "train");
  for (const auto& c : p.chunks) offered.insert(c.percept);
  EXPECT_EQ(offered, (std::set<int>{1}));
  for (size_t r = 0; r < m.labels.size(); ++r) {
    EXPECT_EQ(p.labels.labels[r], m.labels[r]);
    EXPECT_EQ(p.blob_ids[r] >= 0, m.labels[r] == 1) << "row " << r;
  }
}

// The default chunks (docs/percepts.md "Document frequency"): the paper's blobs, only the
// kDefaultMaxChunks of largest area x idf offered, against the brute force over every blob
// (ties keep the earlier blob; the kept blobs stay in their order).
TEST(PerceiverDefaults, TheThreeBlobsOfLargestAreaTimesIdf) {
  const features::FrameFeatures train = features::extract_scalar(random_image(3), params());
  const model::Model m = model_of(train);
  pipeline::PerceiveOptions defaults;
  EXPECT_FALSE(defaults.blobs.merge_percepts);
  EXPECT_EQ(defaults.max_chunks, pipeline::kDefaultMaxChunks);
  EXPECT_EQ(pipeline::kDefaultMaxChunks, 3);
  defaults.device = "scalar";
  const pipeline::Perception p = pipeline::Perceiver(m, defaults).perceive_features(train, "train");
  const pipeline::Perception every = pipeline::Perceiver(m, scalar()).perceive_features(train, "train");
  ASSERT_GT(every.chunks.size(), 3u);
  const std::vector<double> idf = m.idf_weights();
  std::vector<std::pair<double, size_t>> ranked;  // (-score, blob): ascending = best first, earlier blob on ties
  for (size_t b = 0; b < every.chunks.size(); ++b)
    ranked.emplace_back(-double(every.chunks[b].area) * idf[static_cast<size_t>(every.chunks[b].percept) - 1], b);
  std::sort(ranked.begin(), ranked.end());
  std::vector<size_t> kept{ranked[0].second, ranked[1].second, ranked[2].second};
  std::sort(kept.begin(), kept.end());
  ASSERT_EQ(p.chunks.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    const scene::Chunk& want = every.chunks[kept[i]];
    EXPECT_EQ(p.chunks[i].percept, want.percept) << "chunk " << i;
    EXPECT_EQ(p.chunks[i].area, want.area) << "chunk " << i;
    EXPECT_EQ(p.chunks[i].blob, static_cast<int>(i));
  }
  EXPECT_EQ(p.chunks[0].percept, 1) << "the percept of nonzero idf comes first";
  for (size_t r = 0; r < p.blob_ids.size(); ++r) {
    const int32_t b = every.blob_ids[r];
    const auto at = std::find(kept.begin(), kept.end(), static_cast<size_t>(b));
    if (b >= 0 && at != kept.end()) {
      EXPECT_EQ(p.blob_ids[r], at - kept.begin()) << "row " << r;
    }
    else EXPECT_EQ(p.blob_ids[r], -1) << "row " << r << " of a blob not kept";
  }
}
