// The 3-way search tree against brute force, its flat arrays and their validation, FLANN.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "features/distance.hpp"
#include "features/feature_set.hpp"
#include "index/flann_baseline.hpp"
#include "index/nearest.hpp"
#include "index/search_tree.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using features::FeatureSet;

namespace {

// Clustered sparse rows: class c puts its pixels in a few bins near its own colour bin and
// has its own texture profile; label = class (0 for the noise rows).
std::shared_ptr<FeatureSet> clustered(size_t rows, int classes, uint64_t seed, std::vector<int>* labels,
                                      double noise = 0.1) {
  util::Rng rng(seed);
  auto s = std::make_shared<FeatureSet>();
  s->hist_bins = 10000;
  s->texture_dims = 8;
  s->window_pixels = 225;
  std::vector<int> base(classes);
  std::vector<std::vector<double>> prof(classes, std::vector<double>(8)), share(classes, std::vector<double>(4));
  for (int c = 0; c < classes; ++c) {
    base[c] = static_cast<int>(rng.below(9000));
    for (auto& x : prof[c]) x = rng.uniform(0.05, 0.25);
    double sum = 0;
    for (auto& x : share[c]) sum += (x = rng.uniform(0.1, 1.0));
    for (auto& x : share[c]) x /= sum;
  }
  labels->clear();
  for (size_t r = 0; r < rows; ++r) {
    const bool is_noise = rng.bernoulli(noise);
    const int c = static_cast<int>(rng.below(classes));
    const int b0 = is_noise ? static_cast<int>(rng.below(9000)) : base[c];
    int left = 225;
    for (int k = 0; k < 4 && left > 0; ++k) {
      const int n = k == 3 ? left
                           : std::clamp(static_cast<int>(std::lround(225 * (is_noise ? rng.uniform(0, 0.5) : share[c][k]) +
                                                                     6 * rng.normal())),
                                        0, left);
      if (n > 0) {
        s->hist_indices.push_back(b0 + k * 10);
        s->hist_counts.push_back(static_cast<uint16_t>(n));
      }
      left -= n;
    }
    s->hist_indptr.push_back(static_cast<int64_t>(s->hist_indices.size()));
    for (int d = 0; d < 8; ++d)
      s->texture.push_back(static_cast<float>(std::max(0.0, (is_noise ? rng.uniform(0, 0.3) : prof[c][d]) + 0.02 * rng.normal())));
    labels->push_back(is_noise ? 0 : c + 1);
  }
  s->Check("test set");
  return s;
}

// A database and queries drawn from the same classes (the last `queries` rows are queries).
void db_and_queries(size_t rows, size_t queries, int classes, uint64_t seed, std::shared_ptr<FeatureSet>* db,
                    std::vector<int>* labels, std::shared_ptr<FeatureSet>* q) {
  std::vector<int> all_labels;
  const auto all = clustered(rows + queries, classes, seed, &all_labels);
  std::vector<size_t> a, b;
  for (size_t r = 0; r < rows + queries; ++r) (r < rows ? a : b).push_back(r);
  *db = std::make_shared<FeatureSet>(all->subset(a));
  *q = std::make_shared<FeatureSet>(all->subset(b));
  labels->assign(all_labels.begin(), all_labels.begin() + rows);
}

}  // namespace

TEST(QueryDistance, EqualsFeatureDistance) {
  std::vector<int> labels;
  const auto db = clustered(200, 4, 1, &labels);
  index::QueryDistance qd(*db);
  for (size_t a = 0; a < db->rows(); a += 13) {
    qd.load(*db, a);
    for (size_t b = 0; b < db->rows(); b += 7) EXPECT_NEAR(qd(b), features::distance(*db, a, *db, b), 1e-12);
  }
}

TEST(SearchTree, AllLeavesGiveExactNearestNeighbour) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(1500, 300, 6, 2, &db, &labels, &q);
  index::BruteForce exact(db, labels);
  index::SearchTree tree(db, labels);
  const int all = static_cast<int>(tree.leaves());
  for (size_t r = 0; r < q->rows(); ++r) {
    const auto e = exact.search(*q, r), t = tree.search(*q, r, all);
    EXPECT_EQ(t.distance, e.distance) << "query " << r;
    EXPECT_EQ(t.index, e.index) << "query " << r;
    EXPECT_EQ(t.distance_computations, db->rows() + tree.nodes() - 1);
  }
}

// The gate: a pure leaf answers with its centre only within the gate, else it is searched. A
// database row then finds itself (distance 0; its descent follows its own assignment), the label
// is the ungated one (greedy descent: one leaf), and the distance lies between the exact one and the ungated one.
TEST(SearchTree, GatedSearchIsExactOverTheReachedLeaf) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(3000, 300, 6, 7, &db, &labels, &q);
  index::SearchTreeOptions o;
  o.leaf_size = 20;
  for (const double spill : {0.0, 0.2}) {
    o.spill = spill;
    index::SearchTree tree(db, labels, o);
    index::BruteForce exact(db, labels);
    size_t pure_answers = 0;
    for (size_t r = 0; r < db->rows(); r += 5) {
      const auto g = tree.search(*db, r, 1, 0.0);
      EXPECT_EQ(g.distance, 0.0) << "row " << r;
      EXPECT_EQ(g.label, labels[r]) << "row " << r;
      pure_answers += tree.search(*db, r).distance > 0.0;
    }
    EXPECT_GT(pure_answers, 0u) << "no pure-leaf shortcut was taken: the test proves nothing";
    for (size_t r = 0; r < q->rows(); ++r) {
      const auto plain = tree.search(*q, r), g = tree.search(*q, r, 1, 0.0);
      if (spill == 0.0) {
        EXPECT_EQ(g.label, plain.label) << "query " << r;  // one leaf, pure or searched
      }
      EXPECT_LE(g.distance, plain.distance) << "query " << r;
      EXPECT_GE(g.distance, exact.search(*q, r).distance) << "query " << r;
    }
  }
}

TEST(SearchTree, StructureAndLabelAgreement) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(4000, 600, 8, 4, &db, &labels, &q);
  index::SearchTreeOptions o;
  index::SearchTree tree(db, labels, o);
  const auto& t = tree.arrays();
  for (size_t i = 0; i < tree.nodes(); ++i)
    if (t.child_count[i] == 0) {
      bool pure = true;
      for (int64_t k = t.member_begin[i]; k < t.member_begin[i] + t.member_count[i]; ++k)
        pure &= labels[t.members[k]] == labels[t.members[t.member_begin[i]]];
      EXPECT_TRUE(pure || t.member_count[i] <= o.leaf_size) << "node " << i;
      EXPECT_EQ(t.label[i] >= 0, pure) << "node " << i;
    }
  index::BruteForce exact(db, labels);
  size_t agree = 0, computations = 0;
  for (size_t r = 0; r < q->rows(); ++r) {
    const auto a = tree.search(*q, r);
    agree += a.label == exact.search(*q, r).label;
    computations += a.distance_computations;
  }
  EXPECT_GE(static_cast<double>(agree) / q->rows(), 0.9);
  // A wider best-bin-first search agrees at least as well here.
  size_t agree8 = 0;
  for (size_t r = 0; r < q->rows(); ++r) agree8 += tree.search(*q, r, 8).label == exact.search(*q, r).label;
  EXPECT_GE(agree8, agree);
}

TEST(SearchTree, DeterministicForASeed) {
  std::vector<int> labels;
  const auto db = clustered(2000, 5, 6, &labels);
  index::SearchTreeOptions o;
  o.seed = 42;
  index::SearchTree a(db, labels, o), b(db, labels, o);
  EXPECT_EQ(a.arrays().centre, b.arrays().centre);
  EXPECT_EQ(a.arrays().members, b.arrays().members);
  EXPECT_EQ(a.arrays().child_begin, b.arrays().child_begin);
  o.seed = 43;
  index::SearchTree c(db, labels, o);
  EXPECT_NE(a.arrays().centre, c.arrays().centre);
}

TEST(SearchTree, FromArraysRoundTripAndRejectsCorruption) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(1200, 100, 5, 7, &db, &labels, &q);
  index::SearchTree tree(db, labels);
  const auto copy = index::SearchTree::from_arrays(db, labels, tree.arrays());
  for (size_t r = 0; r < q->rows(); ++r) {
    EXPECT_EQ(copy.search(*q, r).index, tree.search(*q, r).index);
    EXPECT_EQ(copy.search(*q, r).label, tree.search(*q, r).label);
  }
  auto expect_reject = [&](const char* field, auto corrupt) {
    index::TreeArrays t = tree.arrays();
    corrupt(t);
    try {
      index::SearchTree::from_arrays(db, labels, t);
      ADD_FAILURE() << "accepted corrupt " << field;
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  size_t inner = 0, leaf = 0;
  while (tree.arrays().child_count[inner] == 0) ++inner;
  while (tree.arrays().child_count[leaf] != 0) ++leaf;
  expect_reject("child_begin", [&](index::TreeArrays& t) { t.child_begin[inner] = static_cast<int64_t>(t.centre.size()); });
  expect_reject("child_begin", [&](index::TreeArrays& t) { t.child_begin[inner] = -5; });
  expect_reject("child_begin", [&](index::TreeArrays& t) { t.child_begin[inner] = 0; });  // a cycle to the root
  expect_reject("child_count", [&](index::TreeArrays& t) { t.child_count[inner] = 99; });
  expect_reject("label", [&](index::TreeArrays& t) { t.label.pop_back(); });
  expect_reject("member_count", [&](index::TreeArrays& t) { t.member_count.push_back(1); });
  expect_reject("members", [&](index::TreeArrays& t) { t.members.pop_back(); });
  expect_reject("members", [&](index::TreeArrays& t) { t.members[t.member_begin[leaf]] = 1 << 30; });
  expect_reject("members", [&](index::TreeArrays& t) { t.members[0] = t.members[t.members.size() - 1]; });
  expect_reject("member_begin", [&](index::TreeArrays& t) { t.member_begin[leaf] = static_cast<int64_t>(t.members.size()); });
  expect_reject("centre", [&](index::TreeArrays& t) { t.centre[leaf] = -3; });
  expect_reject("centre", [&](index::TreeArrays& t) { t.centre[0] = 0; });
  expect_reject("branching", [&](index::TreeArrays& t) { t.branching = 1; });
  EXPECT_THROW(index::SearchTree::from_arrays(db, std::vector<int>(5, 0), tree.arrays()), util::InputError);
}

TEST(QueryDistance, PackedRowsBitIdentical) {
  std::vector<int> labels;
  const auto db = clustered(300, 4, 3, &labels);
  std::vector<int64_t> order;
  for (size_t r = 0; r < db->rows(); ++r) order.push_back(static_cast<int64_t>((r * 37) % db->rows()));
  order.push_back(-1);  // an empty position is allowed (never used)
  const auto packed = index::PackedRows::of(*db, order);
  ASSERT_EQ(packed.size(), order.size());
  index::QueryDistance qd(*db);
  for (size_t a = 0; a < db->rows(); a += 11) {
    qd.load(*db, a);
    for (size_t p = 0; p + 1 < packed.size(); ++p) ASSERT_EQ(qd(packed, p), qd(order[p])) << a << " " << p;
  }
}

TEST(SearchTree, CentreTrialsTreeIsExactWithAllLeavesAndRoundTrips) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(1500, 200, 6, 7, &db, &labels, &q);
  index::BruteForce exact(db, labels);
  index::SearchTreeOptions o;
  o.centre_trials = 4;
  index::SearchTree tree(db, labels, o);
  const auto copy = index::SearchTree::from_arrays(db, labels, tree.arrays(), o);
  const int all = static_cast<int>(tree.leaves());
  for (size_t r = 0; r < q->rows(); ++r) {
    const auto e = exact.search(*q, r), t = tree.search(*q, r, all);
    EXPECT_EQ(t.distance, e.distance) << "query " << r;
    EXPECT_EQ(t.index, e.index) << "query " << r;
    EXPECT_EQ(copy.search(*q, r).index, tree.search(*q, r).index);
  }
}

TEST(SearchTree, SpillDescentAgainstBruteForce) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(4000, 600, 8, 4, &db, &labels, &q);
  index::BruteForce exact(db, labels);
  index::QueryDistance qd(*db);
  index::SearchTreeOptions paper, spill;
  spill.spill = 0.1;
  spill.max_leaves = 8;
  index::SearchTree a(db, labels, paper);
  const auto b = index::SearchTree::from_arrays(db, labels, a.arrays(), spill);
  size_t agree_a = 0, agree_b = 0, comps_a = 0, comps_b = 0;
  for (size_t r = 0; r < q->rows(); ++r) {
    const auto e = exact.search(*q, r), x = a.search(*q, r), y = b.search(*q, r);
    agree_a += x.label == e.label;
    agree_b += y.label == e.label;
    comps_a += x.distance_computations;
    comps_b += y.distance_computations;
    // The answer is a real row at its true distance, never nearer than the exact NN.
    ASSERT_GE(y.index, 0);
    qd.load(*q, r);
    EXPECT_EQ(y.distance, qd(static_cast<size_t>(y.index))) << "query " << r;
    EXPECT_GE(y.distance, e.distance);
    EXPECT_LE(y.distance, x.distance) << "the spill descent includes the greedy path";
  }
  EXPECT_GE(agree_b, agree_a);
  EXPECT_GE(comps_b, comps_a);
  // A spill wide enough to reach every leaf is the exact search.
  index::SearchTreeOptions wide;
  wide.spill = 10.0;
  wide.max_leaves = static_cast<int>(a.leaves());
  const auto c = index::SearchTree::from_arrays(db, labels, a.arrays(), wide);
  size_t exact_hits = 0;
  for (size_t r = 0; r < q->rows(); r += 5) exact_hits += c.search(*q, r).distance == exact.search(*q, r).distance;
  EXPECT_GT(exact_hits, 0u);
}

TEST(SearchTree, RejectsBadOptionsAndLayouts) {
  std::vector<int> labels;
  const auto db = clustered(100, 2, 9, &labels);
  index::SearchTreeOptions o;
  o.branching = 1;
  EXPECT_THROW(index::SearchTree(db, labels, o), util::InputError);
  o = {};
  o.leaf_size = 0;
  EXPECT_THROW(index::SearchTree(db, labels, o), util::InputError);
  EXPECT_THROW(index::SearchTree(db, std::vector<int>(3, 0)), util::InputError);
  for (int field = 0; field < 3; ++field) {
    index::SearchTreeOptions bad;
    if (field == 0) bad.centre_trials = 0;
    if (field == 1) bad.spill = -0.1;
    if (field == 2) bad.max_leaves = 0;
    EXPECT_THROW(bad.Check(), util::InputError) << field;
  }
  index::SearchTree tree(db, labels);
  FeatureSet other = *db;
  other.texture_dims = 4;
  other.texture.resize(other.rows() * 4);
  EXPECT_THROW(tree.search(other, 0), util::InputError);
}

TEST(FlannBaseline, ManyChecksGiveTheExactDistance) {
  std::vector<int> labels;
  std::shared_ptr<FeatureSet> db, q;
  db_and_queries(800, 60, 5, 10, &db, &labels, &q);
  index::BruteForce exact(db, labels);
  index::FlannBaseline fl(db, labels);
  for (size_t r = 0; r < q->rows(); ++r) {
    const auto e = exact.search(*q, r), f = fl.search(*q, r, static_cast<int>(db->rows()));
    EXPECT_NEAR(f.distance, e.distance, 1e-4 * (1 + e.distance)) << "query " << r;  // FLANN works in float
    EXPECT_GT(f.distance_computations, 0u);
  }
}
