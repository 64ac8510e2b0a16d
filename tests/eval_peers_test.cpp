// The retrieval peers of `evaluate` (orb, orb_bow, hsv, percepts_tfidf, window_nn), TF-IDF against hand
// computation, the vocabulary tree's invariants and bad input. Synthetic frames throughout;
// the shared hallway frames, when present beside the repository, add one real-frame check.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/peers.hpp"
#include "util/error.hpp"
#include "expect_input_error.hpp"

using namespace wmscene;
using eval::FrameDescriptors;
using eval::PeerOptions;
using eval::SparseVector;
using eval::TfidfIndex;
using eval::TfidfScore;
using eval::VocabularyOptions;
using eval::VocabularyTree;

namespace {

// A textured 320 x 240 frame: blurred noise over a frame-specific base colour, with filled
// and outlined rectangles and circles of random colours at random places.
cv::Mat synthetic_frame(uint64_t seed) {
  cv::RNG rng(seed);
  const cv::Size size(320, 240);
  cv::Mat noise(size, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  const cv::Scalar base(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256));
  cv::Mat frame;
  cv::addWeighted(noise, 0.5, cv::Mat(size, CV_8UC3, base), 0.5, 0.0, frame);
  for (int i = 0; i < 30; ++i) {
    const cv::Scalar colour(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256));
    const cv::Point p(rng.uniform(0, size.width), rng.uniform(0, size.height));
    const int thickness = rng.uniform(0, 2) == 0 ? cv::FILLED : 2;
    if (rng.uniform(0, 2) == 0)
      cv::rectangle(frame, p, p + cv::Point(rng.uniform(8, 60), rng.uniform(8, 60)), colour, thickness);
    else
      cv::circle(frame, p, rng.uniform(5, 30), colour, thickness);
  }
  return frame;
}

// frame moved by (dx, dy) pixels (border replicated), then every channel + add (saturated).
cv::Mat shifted_brighter(const cv::Mat& frame, int dx, int dy, int add) {
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::Mat out;
  cv::warpAffine(frame, out, m, frame.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  out += cv::Scalar::all(add);
  return out;
}

size_t argmax(const std::vector<double>& v) {
  return static_cast<size_t>(std::max_element(v.begin(), v.end()) - v.begin());
}

std::vector<const FrameDescriptors*> pointers(const std::vector<FrameDescriptors>& frames) {
  std::vector<const FrameDescriptors*> out;
  for (const auto& f : frames) out.push_back(&f);
  return out;
}

// Frames shared by the pixel peers' tests (described once).
class PixelPeers : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    for (uint64_t s = 0; s < kFrames; ++s) {
      images_.push_back(synthetic_frame(100 + s));
      descriptors_.push_back(eval::describe_frame(images_.back(), PeerOptions()));
    }
  }
  static void TearDownTestSuite() {
    images_.clear();
    descriptors_.clear();
  }
  static constexpr uint64_t kFrames = 6;
  static std::vector<cv::Mat> images_;
  static std::vector<FrameDescriptors> descriptors_;
};
std::vector<cv::Mat> PixelPeers::images_;
std::vector<FrameDescriptors> PixelPeers::descriptors_;

}  // namespace

// ---- per-frame descriptors ----------------------------------------------------------------

TEST(DescribeFrame, OrbRowsAndNormalisedHistogram) {
  const PeerOptions o;
  const FrameDescriptors d = eval::describe_frame(synthetic_frame(1), o);
  EXPECT_EQ(d.orb.type(), CV_8UC1);
  EXPECT_EQ(d.orb.cols, 32);
  EXPECT_GT(d.orb.rows, 200);
  EXPECT_LE(d.orb.rows, o.orb_features);
  ASSERT_EQ(d.hsv.size(), static_cast<size_t>(o.hsv_h * o.hsv_s * o.hsv_v));
  double sum = 0.0;
  for (float x : d.hsv) {
    EXPECT_GE(x, 0.0f);
    sum += x;
  }
  EXPECT_NEAR(sum, 1.0, 1e-5);
  EXPECT_TRUE(d.tokens.empty());
}

TEST(DescribeFrame, HistogramBinsOfPlainColours) {
  // Pure red (H 0, S 255, V 255) in the left half, black (H 0, S 0, V 0) in the right half.
  cv::Mat frame(40, 40, CV_8UC3, cv::Scalar(0, 0, 0));
  frame(cv::Rect(0, 0, 20, 40)).setTo(cv::Scalar(0, 0, 255));
  PeerOptions o;
  const FrameDescriptors d = eval::describe_frame(frame, o);
  const int red = (0 * o.hsv_s + (o.hsv_s - 1)) * o.hsv_v + (o.hsv_v - 1);
  EXPECT_FLOAT_EQ(d.hsv[static_cast<size_t>(red)], 0.5f);
  EXPECT_FLOAT_EQ(d.hsv[0], 0.5f);
  EXPECT_EQ(d.orb.cols, 32);  // an empty-but-shaped descriptor matrix when ORB finds little
}

TEST(DescribeFrame, BadFramesAreInputErrors) {
  const PeerOptions o;
  EXPECT_THROW(eval::describe_frame(cv::Mat(), o), util::InputError);
  EXPECT_THROW(eval::describe_frame(cv::Mat(50, 50, CV_8UC1, cv::Scalar(3)), o), util::InputError);
  EXPECT_THROW(eval::describe_frame(cv::Mat(50, 50, CV_16UC3, cv::Scalar::all(3)), o), util::InputError);
}

TEST(PeerOptions, CheckNamesTheField) {
  PeerOptions o;
  EXPECT_NO_THROW(o.Check());
  o.ratio = 1.5;
  test_support::expect_input_error([&] { o.Check(); }, "ratio", "ratio 1.5");
  o = PeerOptions();
  o.vocabulary_branching = 1;
  EXPECT_THROW(o.Check(), util::InputError);
  o = PeerOptions();
  o.hsv_h = 0;
  EXPECT_THROW(eval::make_peer("hsv", o), util::InputError);
}

// ---- the pixel peers ----------------------------------------------------------------------

TEST_P(PixelPeers, EveryTrainingFrameRetrievesItself) {
  auto peer = eval::make_peer(GetParam(), PeerOptions());
  EXPECT_EQ(peer->name(), GetParam());
  peer->train(pointers(descriptors_));
  for (size_t q = 0; q < descriptors_.size(); ++q) {
    const std::vector<double> s = peer->similarities(descriptors_[q]);
    ASSERT_EQ(s.size(), descriptors_.size());
    EXPECT_EQ(argmax(s), q) << GetParam() << ", query " << q;
  }
}

TEST_P(PixelPeers, ShiftedBrighterCopyRetrievesItsFrame) {
  auto peer = eval::make_peer(GetParam(), PeerOptions());
  peer->train(pointers(descriptors_));
  for (size_t q = 0; q < descriptors_.size(); ++q) {
    const cv::Mat moved = shifted_brighter(images_[q], 8, q % 2 == 0 ? 8 : -8, 20);
    const std::vector<double> s = peer->similarities(eval::describe_frame(moved, PeerOptions()));
    ASSERT_EQ(s.size(), descriptors_.size());
    EXPECT_EQ(argmax(s), q) << GetParam() << ", query " << q;
  }
}

TEST_P(PixelPeers, TrainingOnASubsetScoresOnlyThatSubset) {
  // A leave-one-out fold: train on all frames but frame 2; the held-out frame's similarities
  // have one entry per training frame, and a training frame still retrieves itself.
  auto peer = eval::make_peer(GetParam(), PeerOptions());
  std::vector<const FrameDescriptors*> fold;
  for (size_t i = 0; i < descriptors_.size(); ++i)
    if (i != 2) fold.push_back(&descriptors_[i]);
  peer->train(fold);
  EXPECT_EQ(peer->similarities(descriptors_[2]).size(), fold.size());
  EXPECT_EQ(argmax(peer->similarities(descriptors_[3])), 2u);  // frame 3 sits at position 2
}

TEST_P(PixelPeers, SimilaritiesBeforeTrainAreErrors) {
  auto peer = eval::make_peer(GetParam(), PeerOptions());
  EXPECT_THROW(peer->similarities(descriptors_[0]), util::Error);
  EXPECT_THROW(peer->train({}), util::InputError);
  EXPECT_THROW(peer->train({nullptr}), util::InputError);
}

INSTANTIATE_TEST_SUITE_P(Peers, PixelPeers, ::testing::Values("orb", "orb_bow", "dense_orb", "hsv"));

TEST(DenseOrbPeer, VotesEqualBruteForceOverTheConcatenatedTrainingDescriptors) {
  // Each query descriptor's 2-NN over every training frame's dense descriptors at once
  // (cv::BFMatcher), ratio 0.75; the peer's similarity of frame t = its votes / query rows.
  std::vector<FrameDescriptors> frames;
  for (uint64_t s = 0; s < 3; ++s) frames.push_back(eval::describe_frame(synthetic_frame(70 + s), PeerOptions()));
  const FrameDescriptors q = eval::describe_frame(shifted_brighter(synthetic_frame(71), 4, -6, 15), PeerOptions());
  ASSERT_GT(q.dense_orb.rows, 10);
  cv::Mat all;
  std::vector<size_t> frame_of;
  for (size_t t = 0; t < frames.size(); ++t) {
    ASSERT_EQ(frames[t].dense_orb.cols, 32);
    all.push_back(frames[t].dense_orb);
    frame_of.insert(frame_of.end(), static_cast<size_t>(frames[t].dense_orb.rows), t);
  }
  auto peer = eval::make_peer("dense_orb", PeerOptions());
  peer->train(pointers(frames));
  const std::vector<double> s = peer->similarities(q);
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_HAMMING).knnMatch(q.dense_orb, all, knn, 2);
  std::vector<int> votes(frames.size(), 0);
  for (const auto& m : knn)
    if (m.size() == 2 && m[0].distance < 0.75 * m[1].distance) ++votes[frame_of[static_cast<size_t>(m[0].trainIdx)]];
  for (size_t t = 0; t < frames.size(); ++t) EXPECT_DOUBLE_EQ(s[t], double(votes[t]) / q.dense_orb.rows) << t;
  EXPECT_EQ(argmax(s), 1u);
  // The grid: every dense_step pixels, dense_size from the border.
  PeerOptions o;
  o.dense_step = 20;
  const cv::Mat f = synthetic_frame(70);
  const int per_row = (f.cols - 2 * o.dense_size + o.dense_step - 1) / o.dense_step;
  const int rows = (f.rows - 2 * o.dense_size + o.dense_step - 1) / o.dense_step;
  EXPECT_EQ(eval::describe_frame(f, o).dense_orb.rows, per_row * rows);
  o.dense_step = 0;
  EXPECT_THROW(o.Check(), util::InputError);
}

TEST(OrbPeer, SimilarityIsTheNumberOfRatioTestMatches) {
  const FrameDescriptors a = eval::describe_frame(synthetic_frame(7), PeerOptions());
  const FrameDescriptors b = eval::describe_frame(synthetic_frame(8), PeerOptions());
  auto peer = eval::make_peer("orb", PeerOptions());
  peer->train({&a, &b});
  const std::vector<double> s = peer->similarities(a);
  // Matched against itself every descriptor finds a distance-0 twin; only those whose second
  // neighbour is also at 0 (duplicate descriptors) fail the strict ratio test.
  EXPECT_GT(s[0], 0.95 * a.orb.rows);
  EXPECT_LE(s[0], a.orb.rows);
  EXPECT_EQ(s[0], std::floor(s[0]));
  EXPECT_LT(s[1], 0.1 * a.orb.rows);
  // A query without descriptors matches nothing.
  FrameDescriptors empty;
  empty.orb = cv::Mat(0, 32, CV_8UC1);
  EXPECT_EQ(peer->similarities(empty), std::vector<double>(2, 0.0));
  FrameDescriptors wrong;
  wrong.orb = cv::Mat(5, 16, CV_8UC1);
  EXPECT_THROW(peer->similarities(wrong), util::InputError);
}

TEST(OrbPeer, CountsEqualBruteForceBFMatcher) {
  // The peer's own exhaustive 2-NN loop against cv::BFMatcher's knnMatch (k = 2) with the same
  // ratio test: the counts depend only on the two smallest distances, so they must be equal.
  std::vector<FrameDescriptors> frames;
  for (uint64_t s = 0; s < 3; ++s) frames.push_back(eval::describe_frame(synthetic_frame(60 + s), PeerOptions()));
  const FrameDescriptors q = eval::describe_frame(shifted_brighter(synthetic_frame(61), 4, -6, 15), PeerOptions());
  auto peer = eval::make_peer("orb", PeerOptions());
  peer->train(pointers(frames));
  const std::vector<double> s = peer->similarities(q);
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  for (size_t t = 0; t < frames.size(); ++t) {
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(q.orb, frames[t].orb, knn, 2);
    int good = 0;
    for (const auto& m : knn)
      if (m.size() == 2 && m[0].distance < 0.75 * m[1].distance) ++good;
    EXPECT_EQ(s[t], good) << "training frame " << t;
  }
  EXPECT_EQ(argmax(s), 1u);
}

TEST(OrbBowPeer, SameTrainingGivesTheSameScoresInZeroOne) {
  std::vector<FrameDescriptors> frames;
  for (uint64_t s = 0; s < 4; ++s) frames.push_back(eval::describe_frame(synthetic_frame(40 + s), PeerOptions()));
  auto a = eval::make_peer("orb_bow", PeerOptions());
  auto b = eval::make_peer("orb_bow", PeerOptions());
  a->train(pointers(frames));
  b->train(pointers(frames));
  const FrameDescriptors q = eval::describe_frame(shifted_brighter(synthetic_frame(41), 5, 3, 10), PeerOptions());
  const std::vector<double> sa = a->similarities(q);
  EXPECT_EQ(sa, b->similarities(q));
  for (double x : sa) {
    EXPECT_GE(x, 0.0);
    EXPECT_LE(x, 1.0 + 1e-12);
  }
  EXPECT_NEAR(a->similarities(frames[0])[0], 1.0, 1e-12);  // identical vectors: L1 score 1
}

TEST(HsvPeer, SimilarityIsOneMinusHalfL1) {
  FrameDescriptors a, b;
  a.hsv = {0.5f, 0.5f, 0.0f};
  b.hsv = {0.0f, 0.25f, 0.75f};
  auto peer = eval::make_peer("hsv", PeerOptions());
  peer->train({&a, &b});
  const std::vector<double> s = peer->similarities(a);
  EXPECT_NEAR(s[0], 1.0, 1e-12);
  EXPECT_NEAR(s[1], 1.0 - 0.5 * (0.5 + 0.25 + 0.75), 1e-7);
  FrameDescriptors c;
  c.hsv = {1.0f};
  EXPECT_THROW(peer->similarities(c), util::InputError);
}

// ---- percepts_tfidf -----------------------------------------------------------------------

TEST(PerceptsTfidfPeer, RetrievesTheFrameWithTheSameRarePercepts) {
  // Percept 0 (wall) is in every frame and weighs nothing; the rare ones decide.
  std::vector<FrameDescriptors> frames(4);
  frames[0].tokens = {0, 0, 0, 1, 1, 2};
  frames[1].tokens = {0, 0, 3, 4};
  frames[2].tokens = {0, 5, 5, 5, 1};
  frames[3].tokens = {0, 0, 0, 0, 6};
  auto peer = eval::make_peer("percepts_tfidf", PeerOptions());
  EXPECT_THROW(peer->similarities(frames[0]), util::Error);
  peer->train(pointers(frames));
  for (size_t q = 0; q < frames.size(); ++q) {
    const std::vector<double> s = peer->similarities(frames[q]);
    ASSERT_EQ(s.size(), frames.size());
    EXPECT_EQ(argmax(s), q);
    EXPECT_NEAR(s[q], 1.0, 1e-12);
  }
  FrameDescriptors query;
  query.tokens = {0, 0, 0, 0, 0, 0, 4, 99};  // 99 never seen in training: weighs 0
  EXPECT_EQ(argmax(peer->similarities(query)), 1u);
  query.tokens = {0, 99};
  EXPECT_EQ(peer->similarities(query), std::vector<double>(4, 0.0));
  query.tokens = {-1};
  EXPECT_THROW(peer->similarities(query), util::InputError);
}

// ---- window_nn ----------------------------------------------------------------------------

TEST(WindowNnPeer, SimilarityIsTheShareOfWindowVotes) {
  std::vector<FrameDescriptors> frames(3);
  auto peer = eval::make_peer("window_nn", PeerOptions());
  EXPECT_THROW(peer->similarities(frames[0]), util::Error);
  peer->train(pointers(frames));
  FrameDescriptors query;
  query.votes = {2, 2, 0, -1, 2, 7};  // -1 (no row) and 7 (beyond the training list) vote for no frame
  const std::vector<double> s = peer->similarities(query);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_DOUBLE_EQ(s[0], 1.0 / 6);
  EXPECT_DOUBLE_EQ(s[1], 0.0);
  EXPECT_DOUBLE_EQ(s[2], 3.0 / 6);
  EXPECT_EQ(argmax(s), 2u);
  query.votes.clear();
  EXPECT_EQ(peer->similarities(query), std::vector<double>(3, 0.0));
}

// ---- TF-IDF against hand computation ------------------------------------------------------

// Three documents over four words (plus a fifth word in no document):
//   d0 = {0, 0, 1, 2}, d1 = {1, 2}, d2 = {2, 3, 3, 3}
//   n = (1, 2, 3, 1, 0) documents containing each word, N = 3
//   idf = (log 3, log 1.5, log 1 = 0, log 3, 0 for the unseen word)
//   d0: tf (2/4, 1/4, 1/4) -> weights (0.5 log 3, 0.25 log 1.5, 0) = (a, b, 0) with
//       a = 0.5493061443340549, b = 0.1013662770270411
//       L2: (a, b) / sqrt(a^2 + b^2) = (0.9833962686209181, 0.18147115159841573)
//       L1: (a, b) / (a + b)        = (0.8442130422325261, 0.155786957767474)
//   d1: weights (0, 0.5 log 1.5, 0) -> (0, 1, 0) under both norms
//   d2: weights (0, 0, 0, 0.75 log 3) -> word 3 alone, 1 under both norms
class TfidfHand : public ::testing::Test {
 protected:
  const std::vector<std::vector<int>> docs{{0, 0, 1, 2}, {1, 2}, {2, 3, 3, 3}};
};

TEST_F(TfidfHand, IdfMatchesHandComputation) {
  TfidfIndex index(5, TfidfScore::Cosine);
  EXPECT_FALSE(index.trained());
  index.train(docs);
  ASSERT_EQ(index.idf().size(), 5u);
  EXPECT_NEAR(index.idf()[0], 1.0986122886681098, 1e-12);
  EXPECT_NEAR(index.idf()[1], 0.4054651081081644, 1e-12);
  EXPECT_EQ(index.idf()[2], 0.0);  // in every document
  EXPECT_NEAR(index.idf()[3], 1.0986122886681098, 1e-12);
  EXPECT_EQ(index.idf()[4], 0.0);  // in no document
}

TEST_F(TfidfHand, CosineVectorsMatchHandComputation) {
  TfidfIndex index(5, TfidfScore::Cosine);
  index.train(docs);
  ASSERT_EQ(index.documents(), 3u);
  const SparseVector& v0 = index.document_vector(0);
  ASSERT_EQ(v0.size(), 2u);  // word 2 (weight 0) is not stored
  EXPECT_EQ(v0[0].first, 0);
  EXPECT_NEAR(v0[0].second, 0.9833962686209181, 1e-12);
  EXPECT_EQ(v0[1].first, 1);
  EXPECT_NEAR(v0[1].second, 0.18147115159841573, 1e-12);
  ASSERT_EQ(index.document_vector(1), (SparseVector{{1, 1.0}}));
  ASSERT_EQ(index.document_vector(2).size(), 1u);
  EXPECT_EQ(index.document_vector(2)[0].first, 3);
  EXPECT_NEAR(index.document_vector(2)[0].second, 1.0, 1e-12);
  // Cosine: identical bags 1, d0 . d1 = 0.18147..., disjoint bags 0.
  const std::vector<double> s = index.similarities({0, 0, 1, 2});
  EXPECT_NEAR(s[0], 1.0, 1e-12);
  EXPECT_NEAR(s[1], 0.18147115159841573, 1e-12);
  EXPECT_EQ(s[2], 0.0);
  EXPECT_EQ(index.score(index.vector({0}), index.vector({3})), 0.0);
  // Word order and tf scale do not matter once normalised.
  EXPECT_NEAR(index.score(index.vector({2, 1, 0, 0}), index.vector({0, 0, 0, 0, 1, 1})), 1.0, 1e-12);
  // A bag of only weight-0 words is the zero vector and scores 0 against everything.
  EXPECT_TRUE(index.vector({2, 2, 4}).empty());
  EXPECT_EQ(index.similarities({2, 4}), std::vector<double>(3, 0.0));
}

TEST_F(TfidfHand, L1VectorsAndScoreMatchHandComputation) {
  TfidfIndex index(5, TfidfScore::L1);
  index.train(docs);
  const SparseVector& v0 = index.document_vector(0);
  ASSERT_EQ(v0.size(), 2u);
  EXPECT_NEAR(v0[0].second, 0.8442130422325261, 1e-12);
  EXPECT_NEAR(v0[1].second, 0.155786957767474, 1e-12);
  // L1 score 1 - 0.5 |v0 - v1|_1 = 1 - 0.5 (0.8442... + (1 - 0.1557...)) = 0.1557...
  const std::vector<double> s = index.similarities({0, 0, 1, 2});
  EXPECT_NEAR(s[0], 1.0, 1e-12);
  EXPECT_NEAR(s[1], 0.155786957767474, 1e-12);
  EXPECT_EQ(s[2], 0.0);
  EXPECT_NEAR(s[1], 1.0 - 0.5 * (0.8442130422325261 + (1.0 - 0.155786957767474)), 1e-12);
}

TEST(Tfidf, BadInput) {
  EXPECT_THROW(TfidfIndex(0, TfidfScore::L1), util::InputError);
  TfidfIndex index(3, TfidfScore::Cosine);
  EXPECT_THROW(index.vector({0}), util::Error);
  EXPECT_THROW(index.train({}), util::InputError);
  EXPECT_THROW(index.train({{0, 3}}), util::InputError);
  EXPECT_THROW(index.train({{-1}}), util::InputError);
  index.train({{0, 1}, {1, 2}});
  EXPECT_THROW(index.vector({5}), util::InputError);
}

// ---- vocabulary tree ----------------------------------------------------------------------

namespace {

// rows descriptors around `centres` random centres (each bit flipped with probability 1/16).
cv::Mat clustered_descriptors(int rows, int centres, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat c(centres, 32, CV_8UC1);
  rng.fill(c, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out(rows, 32, CV_8UC1);
  for (int r = 0; r < rows; ++r) {
    const uint8_t* src = c.ptr<uint8_t>(rng.uniform(0, centres));
    uint8_t* dst = out.ptr<uint8_t>(r);
    for (int b = 0; b < 32; ++b) {
      uint8_t flip = 0;
      for (int j = 0; j < 8; ++j)
        if (rng.uniform(0, 16) == 0) flip |= static_cast<uint8_t>(1u << j);
      dst[b] = static_cast<uint8_t>(src[b] ^ flip);
    }
  }
  return out;
}

VocabularyOptions vocabulary(int k, int depth, uint64_t seed = 1) {
  VocabularyOptions o;
  o.branching = k;
  o.depth = depth;
  o.seed = seed;
  return o;
}

}  // namespace

TEST(VocabularyTree, SameSeedSameWords) {
  const cv::Mat d = clustered_descriptors(3000, 40, 5);
  VocabularyTree a, b;
  a.build(d, vocabulary(5, 3));
  b.build(d, vocabulary(5, 3));
  EXPECT_EQ(a.words(), b.words());
  EXPECT_EQ(a.training_words(), b.training_words());
  const cv::Mat other = clustered_descriptors(500, 40, 6);
  EXPECT_EQ(a.words_of(other), b.words_of(other));
}

TEST(VocabularyTree, CopyOfATrainingDescriptorFallsInItsLeaf) {
  const cv::Mat d = clustered_descriptors(3000, 40, 7);
  VocabularyTree tree;
  tree.build(d, vocabulary(6, 3));
  const cv::Mat copy = d.clone();
  const std::vector<int> words = tree.words_of(copy);
  ASSERT_EQ(tree.training_words().size(), static_cast<size_t>(d.rows));
  EXPECT_EQ(words, tree.training_words());
  for (int w : words) {
    EXPECT_GE(w, 0);
    EXPECT_LT(w, tree.words());
  }
  EXPECT_EQ(tree.word(copy.ptr<uint8_t>(17)), tree.training_words()[17]);
}

TEST(VocabularyTree, LeavesAtMostKToTheL) {
  const cv::Mat d = clustered_descriptors(4000, 200, 9);
  for (int k : {2, 3, 10}) {
    for (int depth : {1, 2, 3}) {
      VocabularyTree tree;
      tree.build(d, vocabulary(k, depth));
      const int cap = static_cast<int>(std::lround(std::pow(k, depth)));
      EXPECT_LE(tree.words(), cap) << k << "^" << depth;
      EXPECT_GE(tree.words(), std::min(cap, 200) / 2) << k << "^" << depth;  // it does split
      // Every word is used by some training descriptor.
      std::vector<int> used(static_cast<size_t>(tree.words()), 0);
      for (int w : tree.training_words()) used[static_cast<size_t>(w)] = 1;
      EXPECT_EQ(std::count(used.begin(), used.end(), 1), tree.words());
    }
  }
}

TEST(VocabularyTree, FewOrEqualDescriptors) {
  cv::Mat five(5, 32, CV_8UC1);
  cv::RNG(3).fill(five, cv::RNG::UNIFORM, 0, 256);
  VocabularyTree tree;
  tree.build(five, vocabulary(10, 3));
  EXPECT_EQ(tree.words(), 5);  // one leaf per distinct descriptor
  std::vector<int> w = tree.training_words();
  std::sort(w.begin(), w.end());
  EXPECT_EQ(w, (std::vector<int>{0, 1, 2, 3, 4}));

  cv::Mat same(4, 32, CV_8UC1, cv::Scalar(0x5a));
  tree.build(same, vocabulary(10, 3));
  EXPECT_EQ(tree.words(), 1);
  EXPECT_EQ(tree.nodes(), 1u);
}

TEST(VocabularyTree, BadInput) {
  VocabularyTree tree;
  EXPECT_THROW(tree.word(nullptr), util::Error);
  EXPECT_THROW(tree.build(cv::Mat(), vocabulary(10, 3)), util::InputError);
  EXPECT_THROW(tree.build(cv::Mat(4, 16, CV_8UC1, cv::Scalar(1)), vocabulary(10, 3)), util::InputError);
  EXPECT_THROW(tree.build(cv::Mat(4, 32, CV_8UC1, cv::Scalar(1)), vocabulary(1, 3)), util::InputError);
  EXPECT_THROW(tree.build(cv::Mat(4, 32, CV_8UC1, cv::Scalar(1)), vocabulary(10, 0)), util::InputError);
}

// ---- the factory --------------------------------------------------------------------------

TEST(MakePeer, UnknownNameListsTheValidNames) {
  try {
    eval::make_peer("nope", PeerOptions());
    FAIL() << "make_peer(\"nope\") returned";
  } catch (const util::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("nope"), std::string::npos) << what;
    for (const std::string& name : eval::peer_names()) EXPECT_NE(what.find(name), std::string::npos) << what;
  }
  EXPECT_EQ(eval::peer_names(), (std::vector<std::string>{"orb", "orb_bow", "dense_orb", "hsv", "percepts_tfidf", "window_nn"}));
  for (const std::string& name : eval::peer_names()) EXPECT_EQ(eval::make_peer(name, PeerOptions())->name(), name);
}

// ---- real frames (only when the shared hallway is beside the repository) ------------------

TEST(RealFrames, HeldOutHallwayFrameRetrievesANeighbour) {
  const std::filesystem::path dir = std::filesystem::path(WMSCENE_SOURCE_DIR) / ".." / "shared" / "data" /
                                    "rtabmap-hallway" / "lap1";
  if (!std::filesystem::exists(dir / "01.jpg")) GTEST_SKIP() << "no shared hallway frames";
  std::vector<FrameDescriptors> frames;
  for (int i = 1; i <= 42; ++i) {
    char name[16];
    std::snprintf(name, sizeof name, "%02d.jpg", i);
    const cv::Mat image = cv::imread((dir / name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << name;
    frames.push_back(eval::describe_frame(image, PeerOptions()));
  }
  // Leave one out: a held-out frame's best training frame is one of the frames next to it.
  // (Frames away from the ends: the walk is a loop, so frames 1-3 and 40-42 show one place.)
  for (const std::string name : {"orb", "orb_bow"}) {
    for (size_t held : {4u, 9u, 14u, 22u, 31u, 36u}) {
      auto peer = eval::make_peer(name, PeerOptions());
      std::vector<const FrameDescriptors*> fold;
      std::vector<size_t> frame_of;
      for (size_t i = 0; i < frames.size(); ++i)
        if (i != held) {
          fold.push_back(&frames[i]);
          frame_of.push_back(i);
        }
      peer->train(fold);
      const size_t best = frame_of[argmax(peer->similarities(frames[held]))];
      EXPECT_LE(std::abs(static_cast<long>(best) - static_cast<long>(held)), 2) << name << ", frame " << held + 1;
    }
  }
}
