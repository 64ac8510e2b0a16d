// VocabularyTree (eval/peers.hpp): the hierarchical k-majority tree over ORB descriptors that
// gives the orb_bow peer its words.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "eval/peers_internal.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::eval {

using util::require;
using namespace detail;

void VocabularyOptions::Check() const {
  require(branching >= 2 && branching <= 64, "vocabulary branching",
          "must be in [2, 64], got " + std::to_string(branching));
  require(depth >= 1 && depth <= 8, "vocabulary depth", "must be in [1, 8], got " + std::to_string(depth));
  require(std::pow(static_cast<double>(branching), depth) <= 1e7, "vocabulary branching^depth",
          "must be at most 10^7 words, got " + std::to_string(branching) + "^" + std::to_string(depth));
  require(iterations >= 1 && iterations <= 1000, "vocabulary k-means iterations",
          "must be in [1, 1000], got " + std::to_string(iterations));
}

namespace {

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

}  // namespace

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

}  // namespace wmscene::eval
