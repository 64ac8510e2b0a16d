// The ORB peers: ORB descriptors of describe_frame (detected keypoints and the dense grid), the
// orb peer (2-NN ratio-test matches per frame), the dense_orb peer (nearest-descriptor votes)
// and the orb_bow peer (bag of ORB words, TF-IDF through the vocabulary tree).
#include <limits>
#include <mutex>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/peers_internal.hpp"
#include "util/error.hpp"

namespace wmscene::eval::detail {

void describe_orb(const cv::Mat& bgr, const PeerOptions& options, FrameDescriptors& out) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::KeyPoint> keypoints;
  cv::Ptr<cv::ORB> orb = cv::ORB::create(options.orb_features);
  orb->detectAndCompute(grey, cv::noArray(), keypoints, out.orb);
  if (out.orb.empty()) out.orb = cv::Mat(0, kDescriptorBytes, CV_8UC1);
  {  // the dense grid: ORB's binary tests at fixed points, one octave, upright
    const int size = options.dense_size;
    std::vector<cv::KeyPoint> grid;
    for (int y = size; y < grey.rows - size; y += options.dense_step)
      for (int x = size; x < grey.cols - size; x += options.dense_step)
        grid.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(size), 0.0f);
    cv::Ptr<cv::ORB> dense = cv::ORB::create(1, 1.2f, 1, size, 0, 2, cv::ORB::HARRIS_SCORE, size);
    if (!grid.empty()) dense->compute(grey, grid, out.dense_orb);
    if (out.dense_orb.empty()) out.dense_orb = cv::Mat(0, kDescriptorBytes, CV_8UC1);
  }
}

namespace {

// Similarity = number of query descriptors whose nearest training descriptor (Hamming) is
// closer than ratio x the second nearest (Lowe's test, strict). Raw counts, not normalised: the
// evaluator ranks training frames per query, and every frame has about as many descriptors
// (orb_features). A training frame with fewer than two descriptors gets 0. The 2-NN search is
// exhaustive, as cv::BFMatcher(NORM_HAMMING).knnMatch(k = 2) does, and gives the same counts
// (they depend only on the two smallest distances); with -march=native the compiler
// vectorises the popcounts, ~10x faster than BFMatcher on an AVX-512 machine. Training frames
// are spread over cv::parallel_for_ (cv::setNumThreads).
class OrbPeer : public RetrievalPeer {
 public:
  explicit OrbPeer(const PeerOptions& o) : options_(o) {}
  std::string name() const override { return "orb"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    std::vector<std::vector<Bits>> train(frames.size());
    for (size_t i = 0; i < frames.size(); ++i) {
      check_descriptors(frames[i]->orb, "orb peer: training frame " + std::to_string(i));
      train[i] = packed(frames[i]->orb);
    }
    train_ = std::move(train);
    trained_ = true;
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(trained_, name());
    check_descriptors(query.orb, "orb peer: query");
    std::vector<double> out(train_.size(), 0.0);
    const std::vector<Bits> q = packed(query.orb);
    if (q.empty()) return out;
    const double ratio = options_.ratio;
    cv::parallel_for_(cv::Range(0, static_cast<int>(train_.size())), [&](const cv::Range& range) {
      for (int t = range.start; t < range.end; ++t) {
        const std::vector<Bits>& train = train_[static_cast<size_t>(t)];
        if (train.size() < 2) continue;
        int good = 0;
        for (const Bits& x : q) {
          int d1 = std::numeric_limits<int>::max(), d2 = d1;
          for (const Bits& y : train) {
            const int d = hamming(x, y);
            if (d < d2) {
              if (d < d1) {
                d2 = d1;
                d1 = d;
              } else {
                d2 = d;
              }
            }
          }
          if (d1 < ratio * d2) ++good;
        }
        out[static_cast<size_t>(t)] = good;
      }
    });
    return out;
  }

 private:
  static std::vector<Bits> packed(const cv::Mat& m) {
    std::vector<Bits> out(static_cast<size_t>(m.empty() ? 0 : m.rows));
    for (size_t r = 0; r < out.size(); ++r) out[r] = load_bits(m.ptr<uint8_t>(static_cast<int>(r)));
    return out;
  }
  PeerOptions options_;
  std::vector<std::vector<Bits>> train_;
  bool trained_ = false;
};

// Dense ORB: every query descriptor's nearest training descriptor over all training frames
// votes for its frame when it passes the ratio test against the second nearest (exhaustive,
// as cv::BFMatcher(NORM_HAMMING).knnMatch(k = 2) over the concatenated training descriptors);
// similarity = votes / query descriptors. Votes are integers summed per thread, so the result
// does not depend on the threads.
class DenseOrbPeer : public RetrievalPeer {
 public:
  explicit DenseOrbPeer(const PeerOptions& o) : options_(o) {}
  std::string name() const override { return "dense_orb"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    train_.clear();
    frame_of_.clear();
    for (size_t i = 0; i < frames.size(); ++i) {
      const cv::Mat& m = frames[i]->dense_orb;
      check_descriptors(m, "dense_orb peer: training frame " + std::to_string(i));
      for (int r = 0; r < (m.empty() ? 0 : m.rows); ++r) {
        train_.push_back(load_bits(m.ptr<uint8_t>(r)));
        frame_of_.push_back(static_cast<uint32_t>(i));
      }
    }
    frames_ = frames.size();
    trained_ = true;
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(trained_, name());
    check_descriptors(query.dense_orb, "dense_orb peer: query");
    std::vector<double> out(frames_, 0.0);
    const int n = query.dense_orb.empty() ? 0 : query.dense_orb.rows;
    if (n == 0 || train_.size() < 2) return out;
    std::vector<int64_t> votes(frames_, 0);
    std::mutex merge;
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      std::vector<int64_t> local(frames_, 0);
      for (int q = range.start; q < range.end; ++q) {
        const Bits x = load_bits(query.dense_orb.ptr<uint8_t>(q));
        int d1 = std::numeric_limits<int>::max(), d2 = d1;
        size_t best = 0;
        for (size_t t = 0; t < train_.size(); ++t) {
          const int d = hamming(x, train_[t]);
          if (d < d2) {
            if (d < d1) {
              d2 = d1, d1 = d, best = t;
            } else {
              d2 = d;
            }
          }
        }
        if (d1 < options_.ratio * d2) ++local[frame_of_[best]];
      }
      std::lock_guard<std::mutex> lock(merge);
      for (size_t f = 0; f < frames_; ++f) votes[f] += local[f];
    });
    for (size_t f = 0; f < frames_; ++f) out[f] = double(votes[f]) / double(n);
    return out;
  }

 private:
  PeerOptions options_;
  std::vector<Bits> train_;
  std::vector<uint32_t> frame_of_;
  size_t frames_ = 0;
  bool trained_ = false;
};

// Bag of ORB words, scored the way DBoW2 scores (see TfidfScore::L1).
// What this does of DBoW2: a vocabulary tree by hierarchical k-majority on binary descriptors
// (k-means++ seeding, Hamming distance, bitwise-majority centres), leaves as words, a
// descriptor's word by greedy descent, IDF weights log(N / n_i) over the frames, tf = count /
// words of the frame, L1-normalised vectors and the L1 score 1 - 0.5 |v1 - v2|_1 in [0, 1].
// What it does not do:
//  * the vocabulary is learned on each training set (each fold), not offline on a large
//    independent corpus, and it is small (k^L <= 10^4 words by default, ~4 descriptors a
//    word for 41 frames, against the 10^6 words of DBoW2's usual vocabularies);
//  * IDF comes from the training frames themselves, not from the vocabulary's corpus;
//  * no stop-word pruning, no weighting other than TF-IDF, no other scores (L2, chi^2, KL,
//    Bhattacharyya, dot product);
//  * no direct index (node -> features) and so no geometric check between frames;
//  * no inverted index: the query is scored against every training frame (the same scores);
//  * none of the loop-closure logic built on DBoW2 (DLoopDetector): no normalisation by the
//    previous frame's score, no temporal consistency, no islands of neighbouring frames.
class OrbBowPeer : public RetrievalPeer {
 public:
  explicit OrbBowPeer(const PeerOptions& o) : options_(o) {}
  std::string name() const override { return "orb_bow"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    std::vector<cv::Mat> parts;
    std::vector<int> rows;
    for (size_t i = 0; i < frames.size(); ++i) {
      check_descriptors(frames[i]->orb, "orb_bow peer: training frame " + std::to_string(i));
      rows.push_back(frames[i]->orb.empty() ? 0 : frames[i]->orb.rows);
      if (rows.back() > 0) parts.push_back(frames[i]->orb);
    }
    trained_ = false;
    tree_ = VocabularyTree();
    if (parts.empty()) {  // no descriptors anywhere: every similarity is 0
      index_ = TfidfIndex(1, TfidfScore::L1);
      index_.train(std::vector<std::vector<int>>(frames.size()));
      trained_ = true;
      return;
    }
    cv::Mat all;
    cv::vconcat(parts, all);
    VocabularyOptions v;
    v.branching = options_.vocabulary_branching;
    v.depth = options_.vocabulary_depth;
    v.iterations = options_.kmeans_iterations;
    v.seed = options_.seed;
    tree_.build(all, v);
    std::vector<std::vector<int>> bags(frames.size());
    const auto& words = tree_.training_words();
    size_t at = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      bags[i].assign(words.begin() + static_cast<std::ptrdiff_t>(at),
                     words.begin() + static_cast<std::ptrdiff_t>(at + static_cast<size_t>(rows[i])));
      at += static_cast<size_t>(rows[i]);
    }
    index_ = TfidfIndex(tree_.words(), TfidfScore::L1);
    index_.train(bags);
    trained_ = true;
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(trained_, name());
    check_descriptors(query.orb, "orb_bow peer: query");
    if (!tree_.built()) return std::vector<double>(index_.documents(), 0.0);
    return index_.similarities(tree_.words_of(query.orb));
  }

 private:
  PeerOptions options_;
  VocabularyTree tree_;
  TfidfIndex index_{1, TfidfScore::L1};
  bool trained_ = false;
};

}  // namespace

std::unique_ptr<RetrievalPeer> make_orb_peer(const PeerOptions& options) { return std::make_unique<OrbPeer>(options); }
std::unique_ptr<RetrievalPeer> make_dense_orb_peer(const PeerOptions& options) {
  return std::make_unique<DenseOrbPeer>(options);
}
std::unique_ptr<RetrievalPeer> make_orb_bow_peer(const PeerOptions& options) {
  return std::make_unique<OrbBowPeer>(options);
}

}  // namespace wmscene::eval::detail
