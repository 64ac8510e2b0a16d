#include "eval/peers.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::eval {

using util::require;

namespace {

constexpr int kDescriptorBytes = 32;

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// Throws InputError unless m is an N x 32 CV_8U descriptor matrix (or empty).
void check_descriptors(const cv::Mat& m, const std::string& what) {
  if (m.empty()) return;
  require(m.type() == CV_8UC1 && m.cols == kDescriptorBytes, what,
          "ORB descriptors must be N x 32 CV_8U, got " + std::to_string(m.rows) + " x " +
              std::to_string(m.cols) + " of type " + std::to_string(m.type()));
}

void check_frames(const std::vector<const FrameDescriptors*>& frames, const std::string& peer) {
  require(!frames.empty(), peer + " peer: train", "no training frames");
  for (size_t i = 0; i < frames.size(); ++i)
    require(frames[i] != nullptr, peer + " peer: train", "training frame " + std::to_string(i) + " is null");
}

}  // namespace

// ---- options ------------------------------------------------------------------------------

void PeerOptions::Check() const {
  require(orb_features >= 1 && orb_features <= 100000, "PeerOptions.orb_features",
          "must be in [1, 100000], got " + std::to_string(orb_features));
  require(ratio > 0.0 && ratio <= 1.0, "PeerOptions.ratio", "must be in (0, 1], got " + std::to_string(ratio));
  VocabularyOptions v;
  v.branching = vocabulary_branching;
  v.depth = vocabulary_depth;
  v.iterations = kmeans_iterations;
  v.seed = seed;
  v.Check();
  require(hsv_h >= 1 && hsv_h <= 180, "PeerOptions.hsv_h", "must be in [1, 180], got " + std::to_string(hsv_h));
  require(hsv_s >= 1 && hsv_s <= 256, "PeerOptions.hsv_s", "must be in [1, 256], got " + std::to_string(hsv_s));
  require(hsv_v >= 1 && hsv_v <= 256, "PeerOptions.hsv_v", "must be in [1, 256], got " + std::to_string(hsv_v));
  require(dense_step >= 1 && dense_step <= 1024, "PeerOptions.dense_step", "must be in [1, 1024], got " + std::to_string(dense_step));
  require(dense_size >= 8 && dense_size <= 255, "PeerOptions.dense_size", "must be in [8, 255], got " + std::to_string(dense_size));
}

void VocabularyOptions::Check() const {
  require(branching >= 2 && branching <= 64, "vocabulary branching",
          "must be in [2, 64], got " + std::to_string(branching));
  require(depth >= 1 && depth <= 8, "vocabulary depth", "must be in [1, 8], got " + std::to_string(depth));
  require(std::pow(static_cast<double>(branching), depth) <= 1e7, "vocabulary branching^depth",
          "must be at most 10^7 words, got " + std::to_string(branching) + "^" + std::to_string(depth));
  require(iterations >= 1 && iterations <= 1000, "vocabulary k-means iterations",
          "must be in [1, 1000], got " + std::to_string(iterations));
}

// ---- per-frame descriptors ----------------------------------------------------------------

FrameDescriptors describe_frame(const cv::Mat& bgr, const PeerOptions& options) {
  options.Check();
  require(!bgr.empty(), "describe_frame", "empty frame");
  require(bgr.type() == CV_8UC3, "describe_frame",
          "frame must be 8-bit BGR (CV_8UC3), got type " + std::to_string(bgr.type()));
  FrameDescriptors out;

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

  // OpenCV's 8-bit HSV: H in [0, 180), S and V in [0, 256).
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  const int nh = options.hsv_h, ns = options.hsv_s, nv = options.hsv_v;
  std::array<int, 256> hb{}, sb{}, vb{};
  for (int x = 0; x < 256; ++x) {
    hb[x] = std::min(x * nh / 180, nh - 1);
    sb[x] = x * ns / 256 * nv;
    vb[x] = x * nv / 256;
  }
  std::vector<int64_t> counts(static_cast<size_t>(nh) * ns * nv, 0);
  for (int y = 0; y < hsv.rows; ++y) {
    const uint8_t* p = hsv.ptr<uint8_t>(y);
    for (int x = 0; x < hsv.cols; ++x, p += 3) ++counts[static_cast<size_t>(hb[p[0]] * ns * nv + sb[p[1]] + vb[p[2]])];
  }
  const double total = static_cast<double>(hsv.rows) * hsv.cols;
  out.hsv.resize(counts.size());
  for (size_t i = 0; i < counts.size(); ++i) out.hsv[i] = static_cast<float>(counts[i] / total);
  return out;
}

// ---- TF-IDF -------------------------------------------------------------------------------

TfidfIndex::TfidfIndex(int vocabulary_size, TfidfScore score) : vocabulary_size_(vocabulary_size), score_(score) {
  require(vocabulary_size > 0, "TfidfIndex", "vocabulary size must be > 0, got " + std::to_string(vocabulary_size));
}

void TfidfIndex::train(const std::vector<std::vector<int>>& documents) {
  require(!documents.empty(), "TfidfIndex::train", "no documents");
  std::vector<int64_t> containing(static_cast<size_t>(vocabulary_size_), 0);
  std::vector<int> last_seen(static_cast<size_t>(vocabulary_size_), -1);
  for (size_t d = 0; d < documents.size(); ++d) {
    for (int w : documents[d]) {
      require(w >= 0 && w < vocabulary_size_, "TfidfIndex::train",
              "document " + std::to_string(d) + " has word id " + std::to_string(w) + " outside [0, " +
                  std::to_string(vocabulary_size_) + ")");
      if (last_seen[static_cast<size_t>(w)] != static_cast<int>(d)) {
        last_seen[static_cast<size_t>(w)] = static_cast<int>(d);
        ++containing[static_cast<size_t>(w)];
      }
    }
  }
  const double n = static_cast<double>(documents.size());
  idf_.assign(static_cast<size_t>(vocabulary_size_), 0.0);
  for (size_t w = 0; w < idf_.size(); ++w)
    if (containing[w] > 0) idf_[w] = std::log(n / static_cast<double>(containing[w]));
  document_vectors_.clear();
  document_vectors_.reserve(documents.size());
  for (const auto& doc : documents) document_vectors_.push_back(vector(doc));
}

SparseVector TfidfIndex::vector(const std::vector<int>& bag) const {
  if (!trained()) throw util::Error("TfidfIndex::vector: not trained");
  std::vector<int> sorted(bag);
  std::sort(sorted.begin(), sorted.end());
  require(sorted.empty() || (sorted.front() >= 0 && sorted.back() < vocabulary_size_), "TfidfIndex::vector",
          "word id outside [0, " + std::to_string(vocabulary_size_) + ")");
  SparseVector v;
  const double total = static_cast<double>(sorted.size());
  double norm = 0.0;
  for (size_t i = 0; i < sorted.size();) {
    size_t j = i;
    while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
    const double weight = static_cast<double>(j - i) / total * idf_[static_cast<size_t>(sorted[i])];
    if (weight != 0.0) {
      v.emplace_back(sorted[i], weight);
      norm += score_ == TfidfScore::L1 ? std::abs(weight) : weight * weight;
    }
    i = j;
  }
  if (norm > 0.0) {
    if (score_ == TfidfScore::Cosine) norm = std::sqrt(norm);
    for (auto& e : v) e.second /= norm;
  }
  return v;
}

double TfidfIndex::score(const SparseVector& a, const SparseVector& b) const {
  double s = 0.0;
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (a[i].first < b[j].first) {
      ++i;
    } else if (b[j].first < a[i].first) {
      ++j;
    } else {
      const double x = a[i].second, y = b[j].second;
      s += score_ == TfidfScore::L1 ? std::abs(x) + std::abs(y) - std::abs(x - y) : x * y;
      ++i;
      ++j;
    }
  }
  return score_ == TfidfScore::L1 ? 0.5 * s : s;
}

std::vector<double> TfidfIndex::similarities(const std::vector<int>& bag) const {
  const SparseVector q = vector(bag);
  std::vector<double> out(document_vectors_.size());
  for (size_t d = 0; d < out.size(); ++d) out[d] = score(q, document_vectors_[d]);
  return out;
}

// ---- vocabulary tree ----------------------------------------------------------------------

namespace {

struct Bits {
  uint64_t w[4];
  bool operator==(const Bits& o) const {
    return w[0] == o.w[0] && w[1] == o.w[1] && w[2] == o.w[2] && w[3] == o.w[3];
  }
};

inline int hamming(const Bits& a, const uint64_t* b) {
  return __builtin_popcountll(a.w[0] ^ b[0]) + __builtin_popcountll(a.w[1] ^ b[1]) +
         __builtin_popcountll(a.w[2] ^ b[2]) + __builtin_popcountll(a.w[3] ^ b[3]);
}
inline int hamming(const Bits& a, const Bits& b) { return hamming(a, b.w); }

inline Bits load_bits(const uint8_t* p) {
  Bits b;
  std::memcpy(b.w, p, sizeof b.w);
  return b;
}

// spread[v]: byte j = bit j of v (for counting set bits per position 8 bytes at a time).
const std::array<uint64_t, 256>& spread_table() {
  static const std::array<uint64_t, 256> table = [] {
    std::array<uint64_t, 256> t{};
    for (int v = 0; v < 256; ++v)
      for (int j = 0; j < 8; ++j)
        if ((v >> j) & 1) t[static_cast<size_t>(v)] |= uint64_t{1} << (8 * j);
    return t;
  }();
  return table;
}

// Bitwise majority of members (strict: a bit is set when more than half the members have it).
Bits majority(const std::vector<Bits>& data, const std::vector<int>& members) {
  const auto& spread = spread_table();
  std::array<int, 256> count{};
  std::array<uint64_t, kDescriptorBytes> packed{};  // 8 byte-lanes per descriptor byte
  int in_packed = 0;
  auto flush = [&] {
    for (int byte = 0; byte < kDescriptorBytes; ++byte) {
      uint64_t p = packed[static_cast<size_t>(byte)];
      for (int j = 0; j < 8; ++j) count[static_cast<size_t>(byte * 8 + j)] += static_cast<int>((p >> (8 * j)) & 0xff);
      packed[static_cast<size_t>(byte)] = 0;
    }
    in_packed = 0;
  };
  for (int m : members) {
    const auto* bytes = reinterpret_cast<const uint8_t*>(data[static_cast<size_t>(m)].w);
    for (int byte = 0; byte < kDescriptorBytes; ++byte) packed[static_cast<size_t>(byte)] += spread[bytes[byte]];
    if (++in_packed == 255) flush();
  }
  flush();
  uint8_t out[kDescriptorBytes] = {};
  const int n = static_cast<int>(members.size());
  for (int bit = 0; bit < 256; ++bit)
    if (2 * count[static_cast<size_t>(bit)] > n) out[bit / 8] |= static_cast<uint8_t>(1u << (bit % 8));
  return load_bits(out);
}

// Index of the nearest centre (the first one on a tie).
inline int nearest(const Bits& x, const std::vector<Bits>& centres) {
  int best = 0, best_d = std::numeric_limits<int>::max();
  for (size_t c = 0; c < centres.size(); ++c) {
    const int d = hamming(x, centres[c]);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(c);
    }
  }
  return best;
}

}  // namespace

struct VocabularyBuilder {
  const std::vector<Bits>& data;
  const VocabularyOptions& options;
  util::Rng rng;

  // Splits members into clusters: returns the centres (may be fewer than k) and sets assign[i]
  // to the cluster of members[i], consistent with nearest() on the returned centres.
  std::vector<Bits> split(const std::vector<int>& members, std::vector<int>& assign) {
    const int k = options.branching;
    const size_t n = members.size();
    // Up to k + 1 distinct descriptors, in order of first appearance.
    std::vector<Bits> distinct;
    for (int m : members) {
      const Bits& x = data[static_cast<size_t>(m)];
      if (std::find(distinct.begin(), distinct.end(), x) == distinct.end()) {
        distinct.push_back(x);
        if (static_cast<int>(distinct.size()) > k) break;
      }
    }
    assign.assign(n, 0);
    if (static_cast<int>(distinct.size()) <= k) {
      for (size_t i = 0; i < n; ++i) assign[i] = nearest(data[static_cast<size_t>(members[i])], distinct);
      return distinct;
    }
    // k-means++ seeding on squared Hamming distances.
    std::vector<Bits> centres;
    centres.push_back(data[static_cast<size_t>(members[rng.below(n)])]);
    std::vector<double> d2(n);
    for (size_t i = 0; i < n; ++i) {
      const double d = hamming(data[static_cast<size_t>(members[i])], centres[0]);
      d2[i] = d * d;
    }
    while (static_cast<int>(centres.size()) < k) {
      double sum = 0.0;
      for (double v : d2) sum += v;
      if (sum <= 0.0) break;
      const double r = rng.uniform() * sum;
      double acc = 0.0;
      size_t pick = n - 1;
      for (size_t i = 0; i < n; ++i) {
        acc += d2[i];
        if (acc > r && d2[i] > 0.0) {
          pick = i;
          break;
        }
      }
      while (d2[pick] <= 0.0) --pick;  // rounding at the end of the sum: the last candidate
      centres.push_back(data[static_cast<size_t>(members[pick])]);
      for (size_t i = 0; i < n; ++i) {
        const double d = hamming(data[static_cast<size_t>(members[i])], centres.back());
        d2[i] = std::min(d2[i], d * d);
      }
    }
    // k-majority iterations: assignment to the nearest centre, centres = bitwise majority.
    auto assign_all = [&](std::vector<int>& a) {
      for (size_t i = 0; i < n; ++i) a[i] = nearest(data[static_cast<size_t>(members[i])], centres);
    };
    assign_all(assign);
    std::vector<int> next(n);
    std::vector<std::vector<int>> groups(centres.size());
    for (int it = 0; it < options.iterations; ++it) {
      for (auto& g : groups) g.clear();
      for (size_t i = 0; i < n; ++i) groups[static_cast<size_t>(assign[i])].push_back(members[i]);
      for (size_t c = 0; c < centres.size(); ++c)
        if (!groups[c].empty()) centres[c] = majority(data, groups[c]);  // an empty cluster keeps its centre
      assign_all(next);
      const bool stable = next == assign;
      assign.swap(next);
      if (stable) break;
    }
    // Drop empty clusters (order kept, so the nearest centre of every member is unchanged).
    std::vector<int> size(centres.size(), 0), renumber(centres.size(), -1);
    for (int a : assign) ++size[static_cast<size_t>(a)];
    std::vector<Bits> kept;
    for (size_t c = 0; c < centres.size(); ++c)
      if (size[c] > 0) {
        renumber[c] = static_cast<int>(kept.size());
        kept.push_back(centres[c]);
      }
    for (int& a : assign) a = renumber[static_cast<size_t>(a)];
    return kept;
  }
};

void VocabularyTree::build(const cv::Mat& descriptors, const VocabularyOptions& options) {
  options.Check();
  require(!descriptors.empty(), "VocabularyTree::build", "no descriptors");
  check_descriptors(descriptors, "VocabularyTree::build");
  std::vector<Bits> data(static_cast<size_t>(descriptors.rows));
  for (int r = 0; r < descriptors.rows; ++r) data[static_cast<size_t>(r)] = load_bits(descriptors.ptr<uint8_t>(r));

  nodes_.assign(1, Node{});
  words_ = 0;
  training_words_.assign(data.size(), -1);
  VocabularyBuilder builder{data, options, util::Rng(options.seed)};

  // Depth-first: a node's children are created together (contiguous), then expanded in order,
  // so leaves get their words in depth-first order.
  std::vector<int> all(data.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  auto expand = [&](auto& self, int node, const std::vector<int>& members, int level) -> void {
    auto make_leaf = [&] {
      nodes_[static_cast<size_t>(node)].word = words_;
      for (int m : members) training_words_[static_cast<size_t>(m)] = words_;
      ++words_;
    };
    if (level == options.depth) return make_leaf();
    std::vector<int> assign;
    const std::vector<Bits> centres = builder.split(members, assign);
    if (centres.size() <= 1) return make_leaf();
    const int first = static_cast<int>(nodes_.size());
    nodes_[static_cast<size_t>(node)].first_child = first;
    nodes_[static_cast<size_t>(node)].child_count = static_cast<int>(centres.size());
    for (const Bits& c : centres) {
      Node child;
      std::memcpy(child.centre, c.w, sizeof child.centre);
      nodes_.push_back(child);
    }
    std::vector<std::vector<int>> groups(centres.size());
    for (size_t i = 0; i < members.size(); ++i) groups[static_cast<size_t>(assign[i])].push_back(members[i]);
    for (size_t c = 0; c < centres.size(); ++c) self(self, first + static_cast<int>(c), groups[c], level + 1);
  };
  expand(expand, 0, all, 0);
}

int VocabularyTree::word(const uint8_t* descriptor) const {
  if (!built()) throw util::Error("VocabularyTree::word: the tree is not built");
  const Bits x = load_bits(descriptor);
  const Node* node = &nodes_[0];
  while (node->child_count > 0) {
    int best = node->first_child, best_d = std::numeric_limits<int>::max();
    for (int c = node->first_child; c < node->first_child + node->child_count; ++c) {
      const int d = hamming(x, nodes_[static_cast<size_t>(c)].centre);
      if (d < best_d) {
        best_d = d;
        best = c;
      }
    }
    node = &nodes_[static_cast<size_t>(best)];
  }
  return node->word;
}

std::vector<int> VocabularyTree::words_of(const cv::Mat& descriptors) const {
  if (!built()) throw util::Error("VocabularyTree::words_of: the tree is not built");
  check_descriptors(descriptors, "VocabularyTree::words_of");
  std::vector<int> out(static_cast<size_t>(descriptors.empty() ? 0 : descriptors.rows));
  for (size_t r = 0; r < out.size(); ++r) out[r] = word(descriptors.ptr<uint8_t>(static_cast<int>(r)));
  return out;
}

// ---- the peers ----------------------------------------------------------------------------

namespace {

void require_trained(bool trained, const std::string& peer) {
  if (!trained) throw util::Error(peer + " peer: similarities() before train()");
}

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

// Similarity = 1 - 0.5 * L1 distance of the whole-frame histograms (in [0, 1]; the same order
// as -L1).
class HsvPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "hsv"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    const size_t bins = frames[0]->hsv.size();
    require(bins > 0, "hsv peer: training frame 0", "no HSV histogram");
    for (size_t i = 0; i < frames.size(); ++i)
      require(frames[i]->hsv.size() == bins, "hsv peer: training frame " + std::to_string(i),
              "HSV histogram of " + std::to_string(frames[i]->hsv.size()) + " bins, frame 0 has " +
                  std::to_string(bins));
    train_.clear();
    for (const auto* f : frames) train_.push_back(&f->hsv);
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(!train_.empty(), name());
    require(query.hsv.size() == train_[0]->size(), "hsv peer: query",
            "HSV histogram of " + std::to_string(query.hsv.size()) + " bins, training frames have " +
                std::to_string(train_[0]->size()));
    std::vector<double> out(train_.size());
    for (size_t t = 0; t < train_.size(); ++t) {
      const std::vector<float>& h = *train_[t];
      double l1 = 0.0;
      for (size_t b = 0; b < h.size(); ++b) l1 += std::abs(static_cast<double>(query.hsv[b]) - h[b]);
      out[t] = 1.0 - 0.5 * l1;
    }
    return out;
  }

 private:
  std::vector<const std::vector<float>*> train_;
};

// TF-IDF over FrameDescriptors::tokens, cosine similarity. The vocabulary is the ids seen in
// training (0 .. max id); a query id beyond it is in no training frame and so weighs 0.
class PerceptsTfidfPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "percepts_tfidf"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    int max_id = 0;
    std::vector<std::vector<int>> bags;
    for (size_t i = 0; i < frames.size(); ++i) {
      for (int t : frames[i]->tokens) {
        require(t >= 0, "percepts_tfidf peer: training frame " + std::to_string(i),
                "negative token " + std::to_string(t));
        max_id = std::max(max_id, t);
      }
      bags.push_back(frames[i]->tokens);
    }
    index_ = TfidfIndex(max_id + 1, TfidfScore::Cosine);
    index_.train(bags);
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(index_.trained(), name());
    std::vector<int> bag;
    bag.reserve(query.tokens.size());
    for (int t : query.tokens) {
      require(t >= 0, "percepts_tfidf peer: query", "negative token " + std::to_string(t));
      if (t < index_.vocabulary_size()) bag.push_back(t);
    }
    return index_.similarities(bag);
  }

 private:
  TfidfIndex index_{1, TfidfScore::Cosine};
};

// Votes of the query's windows per training frame, as a share of its windows (votes of -1 or
// beyond the training list count for no frame).
class WindowNnPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "window_nn"; }
  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    frames_ = frames.size();
  }
  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(frames_ > 0, name());
    std::vector<double> sim(frames_, 0.0);
    for (int v : query.votes)
      if (v >= 0 && static_cast<size_t>(v) < frames_) sim[static_cast<size_t>(v)] += 1.0;
    if (!query.votes.empty())
      for (double& x : sim) x /= double(query.votes.size());
    return sim;
  }

 private:
  size_t frames_ = 0;
};

}  // namespace

const std::vector<std::string>& peer_names() {
  static const std::vector<std::string> names{"orb", "orb_bow", "dense_orb", "hsv", "percepts_tfidf", "window_nn"};
  return names;
}

std::unique_ptr<RetrievalPeer> make_peer(const std::string& name, const PeerOptions& options) {
  options.Check();
  if (name == "orb") return std::make_unique<OrbPeer>(options);
  if (name == "orb_bow") return std::make_unique<OrbBowPeer>(options);
  if (name == "dense_orb") return std::make_unique<DenseOrbPeer>(options);
  if (name == "hsv") return std::make_unique<HsvPeer>();
  if (name == "percepts_tfidf") return std::make_unique<PerceptsTfidfPeer>();
  if (name == "window_nn") return std::make_unique<WindowNnPeer>();
  throw util::InputError("peer '" + name + "': unknown; valid names: " + join(peer_names()));
}

}  // namespace wmscene::eval
