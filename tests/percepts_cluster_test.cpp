// The excess-of-mass selection of the condensed tree on a constructed tree with known answers,
// and the histogram coarsening (merge / soft bins) against a dense brute force.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <vector>

#include "features/coarsen.hpp"
#include "features/distance.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "percepts/synthetic.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;

namespace {

// 20 rows: A1 = 0..4, A2 = 5..9, B = 10..19; chains of 0.1 inside each; A1-A2 joined at
// `inner`, A-B at 1.0.
std::vector<percepts::MstEdge> two_level_tree(double inner) {
  std::vector<percepts::MstEdge> e;
  for (uint32_t r = 0; r < 20; ++r)
    if (r != 4 && r != 9 && r != 19) e.push_back({r, r + 1, 0.1});
  e.push_back({4, 5, inner});
  e.push_back({9, 10, 1.0});
  return e;
}

std::set<std::set<uint32_t>> groups_of(const percepts::Clustering& cl) {
  std::vector<std::set<uint32_t>> g(static_cast<size_t>(cl.clusters));
  for (uint32_t r = 0; r < cl.labels.size(); ++r)
    if (cl.labels[r] > 0) g[static_cast<size_t>(cl.labels[r] - 1)].insert(r);
  return {g.begin(), g.end()};
}

std::set<uint32_t> range(uint32_t a, uint32_t b) {
  std::set<uint32_t> s;
  for (uint32_t r = a; r < b; ++r) s.insert(r);
  return s;
}

// Synthetic windows in 4 clusters with 30% noise, their exact MST, and the condensed cut's cores
// (min_cluster_size 0.02, no join yet).
struct Cores {
  features::FeatureSet set;
  percepts::ClusterOptions options;
  percepts::Clustering cores;
};
Cores synthetic_cores(size_t rows, uint64_t seed) {
  percepts::SyntheticOptions so;
  so.rows = rows;
  so.clusters = 4;
  so.noise_share = 0.3;
  so.seed = seed;
  Cores c;
  c.set = percepts::synthetic_windows(so);
  const percepts::Mst mst = percepts::minimum_spanning_tree(c.set);
  c.options.min_cluster_size = 0.02;
  c.options.join = "none";
  c.cores = percepts::cut_tree(c.set.rows(), mst.edges, c.options);
  return c;
}

}  // namespace

TEST(ClusterEom, ParentKeptWhenMoreStableThanItsChildren) {
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.25;  // m = 5 rows
  o.join = "none";
  // A's split at 0.15: A's stability 10 * (1/0.15 - 1) = 56.7 exceeds A1 + A2 = 2 * 5 * (10 - 6.67).
  const auto e = two_level_tree(0.15);
  const auto leaf = percepts::cut_tree(20, e, o);
  EXPECT_EQ(groups_of(leaf), (std::set<std::set<uint32_t>>{range(0, 5), range(5, 10), range(10, 20)}));
  o.select = "eom";
  o.max_cluster_size = 1.0;
  const auto eom = percepts::cut_tree(20, e, o);
  EXPECT_EQ(groups_of(eom), (std::set<std::set<uint32_t>>{range(0, 10), range(10, 20)}));
  // The size cap forbids A and B (10 rows > 8): A's children come back, B (a leaf) is left out.
  o.max_cluster_size = 0.4;
  EXPECT_EQ(groups_of(percepts::cut_tree(20, e, o)), (std::set<std::set<uint32_t>>{range(0, 5), range(5, 10)}));
}

TEST(ClusterEom, ChildrenKeptWhenTheSplitIsDeep) {
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.25;
  o.join = "none";
  o.select = "eom";
  o.max_cluster_size = 1.0;
  // A's split at 0.5: A's stability 10 * (2 - 1) = 10 is below A1 + A2 = 2 * 5 * (10 - 2).
  const auto eom = percepts::cut_tree(20, two_level_tree(0.5), o);
  EXPECT_EQ(groups_of(eom), (std::set<std::set<uint32_t>>{range(0, 5), range(5, 10), range(10, 20)}));
  o.select = "nonsense";
  EXPECT_THROW(o.Check(), util::InputError);
  o.select = "eom";
  o.max_cluster_size = 0.0;
  EXPECT_THROW(o.Check(), util::InputError);
}

TEST(ClusterEpsilon, MergesLeavesBornBelowEpsilonIntoTheirAncestor) {
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.25;  // m = 5 rows: leaves A1, A2 (born at 0.15), B (born at 1.0)
  o.join = "none";
  const auto e = two_level_tree(0.15);
  const std::set<std::set<uint32_t>> leaves{range(0, 5), range(5, 10), range(10, 20)};
  const std::set<std::set<uint32_t>> merged{range(0, 10), range(10, 20)};
  o.epsilon = 0.1;  // below every birth: the leaves
  EXPECT_EQ(groups_of(percepts::cut_tree(20, e, o)), leaves);
  o.epsilon = 0.2;  // A1, A2 born at 0.15 < 0.2: their ancestor A (born at 1.0) instead
  EXPECT_EQ(groups_of(percepts::cut_tree(20, e, o)), merged);
  o.epsilon = 5.0;  // every birth below: never the root, so the root's children A and B
  EXPECT_EQ(groups_of(percepts::cut_tree(20, e, o)), merged);
  o.select = "eom";
  EXPECT_THROW(o.Check(), util::InputError);
  o.select = "leaf";
  o.epsilon = -1.0;
  EXPECT_THROW(o.Check(), util::InputError);
}

// The gate against brute force: every row outside the cores takes the label of its nearest core
// row (features::distance over all core rows), except the `unassigned` share of all rows that
// are farthest; the gate is the largest assigned distance.
TEST(ClusterGate, AssignsNearestCoreExceptTheFarthestShare) {
  const Cores c = synthetic_cores(600, 5);  // 8 cores, 216 rows outside them
  const features::FeatureSet& s = c.set;
  const percepts::Clustering& cores = c.cores;
  percepts::ClusterOptions o = c.options;
  ASSERT_GE(cores.clusters, 2);
  std::vector<double> nearest(s.rows(), 0.0);
  std::vector<int> expect = cores.labels;
  std::vector<size_t> outside;
  for (size_t r = 0; r < s.rows(); ++r) {
    if (cores.labels[r] > 0) continue;
    outside.push_back(r);
    double best = std::numeric_limits<double>::infinity();
    for (size_t q = 0; q < s.rows(); ++q) {
      if (cores.labels[q] == 0) continue;
      const double d = features::distance(s, r, s, q);
      if (d < best) best = d, expect[r] = cores.labels[q];
    }
    nearest[r] = best;
  }
  ASSERT_GT(outside.size(), 60u);
  for (double share : {0.0, 0.1}) {
    o.join = "gate";
    o.unassigned = share;
    percepts::Clustering cl = cores;
    percepts::join_cores(s, cl, o);
    const size_t refuse = static_cast<size_t>(std::floor(share * double(s.rows())));
    size_t left = 0;
    for (size_t r : outside) {
      if (cl.labels[r] == 0) {
        ++left;
        EXPECT_GT(nearest[r], cl.gate) << "row " << r;
      } else {
        EXPECT_EQ(cl.labels[r], expect[r]) << "row " << r;
        EXPECT_LE(nearest[r], cl.gate) << "row " << r;
      }
    }
    EXPECT_GE(left, refuse);
    EXPECT_LE(left, refuse + 2);  // distance ties only
    EXPECT_EQ(cl.joined, outside.size() - left);
    if (share == 0.0) {
      EXPECT_TRUE(std::isinf(cl.gate));
    }
  }
}

// Dense brute force: scatter, merge, then (1, 2, 1) along each soft axis in turn.
static std::vector<int64_t> dense_coarse(const features::FeatureSet& s, size_t r, const features::FeatureParams& p,
                                         const features::CoarsenOptions& o) {
  const int H = p.h_bins / o.h_merge, S = p.s_bins / o.s_merge, V = p.v_bins / o.v_merge;
  std::vector<int64_t> d(static_cast<size_t>(H * S * V), 0);
  for (int64_t k = s.hist_indptr[r]; k < s.hist_indptr[r + 1]; ++k) {
    const int b = s.hist_indices[k];
    const int h = b / (p.s_bins * p.v_bins), sv = (b / p.v_bins) % p.s_bins, v = b % p.v_bins;
    const int hq = o.achromatic && sv / o.s_merge == 0 ? 0 : h / o.h_merge;  // achromatic: hue bin 0
    d[static_cast<size_t>((hq * S + sv / o.s_merge) * V + v / o.v_merge)] += s.hist_counts[k];
  }
  const int dims[3] = {H, S, V};
  for (int axis = 0; axis < 3; ++axis) {
    if (o.soft_axes.find("hsv"[axis]) == std::string::npos) continue;
    std::vector<int64_t> out(d.size(), 0);
    for (int h = 0; h < H; ++h)
      for (int sv = 0; sv < S; ++sv)
        for (int v = 0; v < V; ++v) {
          int c[3] = {h, sv, v};
          const int64_t x = d[static_cast<size_t>((h * S + sv) * V + v)];
          for (int off = -1; off <= 1; ++off) {
            int q[3] = {c[0], c[1], c[2]};
            q[axis] += off;
            if (axis == 0) q[0] = (q[0] + H) % H;
            else if (q[axis] < 0 || q[axis] >= dims[axis]) q[axis] = c[axis];
            out[static_cast<size_t>((q[0] * S + q[1]) * V + q[2])] += x * (off == 0 ? 2 : 1);
          }
        }
    d = out;
  }
  return d;
}

TEST(Coarsen, MatchesDenseBruteForce) {
  features::FeatureParams p;
  p.h_bins = 12;
  p.s_bins = 4;
  p.v_bins = 6;
  features::FeatureSet s;
  s.hist_bins = p.hist_bins();
  s.texture_dims = 2;
  s.window_pixels = 25;
  util::Rng rng(7);
  for (int r = 0; r < 40; ++r) {
    std::set<int> bins;
    while (bins.size() < 1 + rng.below(5)) bins.insert(static_cast<int>(rng.below(static_cast<uint64_t>(s.hist_bins))));
    int left = 25;
    int i = 0;
    for (int b : bins) {
      const int c = ++i == static_cast<int>(bins.size()) ? left : 1 + static_cast<int>(rng.below(static_cast<uint64_t>(left - (static_cast<int>(bins.size()) - i))));
      left -= c;
      s.hist_indices.push_back(b);
      s.hist_counts.push_back(static_cast<uint16_t>(c));
    }
    s.hist_indptr.push_back(static_cast<int64_t>(s.hist_indices.size()));
    s.texture.push_back(static_cast<float>(rng.uniform()));
    s.texture.push_back(static_cast<float>(rng.uniform()));
  }
  s.Check("constructed");
  for (const char* soft : {"", "v", "hs", "hsv"})
    for (int vm : {1, 2, 3}) {
      features::CoarsenOptions o;
      o.v_merge = vm;
      o.h_merge = vm == 3 ? 4 : 1;
      o.s_merge = vm == 2 ? 2 : 1;
      o.soft_axes = soft;
      o.achromatic = vm != 1;
      const features::FeatureSet c = features::coarsen(s, p, o);
      c.Check("coarsened");
      ASSERT_EQ(c.rows(), s.rows());
      EXPECT_EQ(c.texture, s.texture);
      EXPECT_EQ(c.window_pixels, 25 << (2 * std::string(soft).size()));
      for (size_t r = 0; r < s.rows(); ++r) {
        const auto want = dense_coarse(s, r, p, o);
        std::vector<int64_t> got(want.size(), 0);
        int64_t total = 0;
        for (int64_t k = c.hist_indptr[r]; k < c.hist_indptr[r + 1]; ++k) {
          got[static_cast<size_t>(c.hist_indices[k])] = c.hist_counts[k];
          total += c.hist_counts[k];
        }
        EXPECT_EQ(got, want) << "row " << r << " " << o.describe();
        EXPECT_EQ(total, c.window_pixels);
      }
    }
  features::CoarsenOptions bad;
  bad.v_merge = 4;  // does not divide 6
  EXPECT_THROW(features::coarsen(s, p, bad), util::InputError);
  bad.v_merge = 1;
  bad.soft_axes = "vv";
  EXPECT_THROW(features::coarsen(s, p, bad), util::InputError);
}

TEST(ClusterJoin, TheTreeSearchAgreesWithTheExactJoin) {
  const Cores c = synthetic_cores(2400, 5);
  const features::FeatureSet& s = c.set;
  const percepts::Clustering& cores = c.cores;
  percepts::ClusterOptions o = c.options;
  ASSERT_GE(cores.clusters, 2);
  size_t outside = 0;
  for (int l : cores.labels) outside += l == 0;
  ASSERT_GT(outside, 300u);
  for (const std::string join : {"nearest-core", "gate"}) {
    o.join = join;
    auto joined = [&](const std::string& search, int checks) {
      percepts::ClusterOptions q = o;
      q.join_search = search;
      q.join_checks = checks;
      percepts::Clustering cl = cores;
      percepts::join_cores(s, cl, q);
      return cl;
    };
    const percepts::Clustering exact = joined("exact", 1), automatic = joined("auto", 1);
    EXPECT_EQ(automatic.labels, exact.labels) << join << ": auto is exact at this size";
    // Every leaf searched: the tree's nearest core row is the exact one.
    const percepts::Clustering all = joined("tree", 100000);
    EXPECT_EQ(all.labels, exact.labels) << join;
    EXPECT_EQ(all.joined, exact.joined) << join;
    // The default budget: nearly the same labels (the nearest row of the leaves reached).
    const percepts::Clustering fast = joined("tree", 8);
    size_t same = 0;
    for (size_t r = 0; r < s.rows(); ++r) same += fast.labels[r] == exact.labels[r];
    EXPECT_GE(double(same), 0.97 * double(s.rows())) << join << ": " << same << " of " << s.rows();
    EXPECT_GT(percepts::adjusted_rand_index(fast.labels, exact.labels), 0.9) << join;
  }
  percepts::ClusterOptions bad = o;
  bad.join_search = "fast";
  EXPECT_THROW(bad.Check(), util::InputError);
  bad = o;
  bad.join_checks = 0;
  EXPECT_THROW(bad.Check(), util::InputError);
}
