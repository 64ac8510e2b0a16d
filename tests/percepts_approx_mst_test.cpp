// The approximate MST (approx_mst.hpp) against the exact one: equal where the kNN graph is
// complete, within the stated bound on synthetic windows, always a spanning tree (also when the
// kNN graph falls apart), deterministic, bad options refused; the adjusted Rand index.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <condition_variable>
#include <csignal>
#include <cmath>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <tuple>

#include "features/feature_set.hpp"
#include "percepts/approx_mst.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "percepts/synthetic.hpp"
#include "percepts/union_find.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using features::FeatureSet;
using percepts::MstEdge;

namespace {

FeatureSet windows(size_t rows, uint64_t seed, int clusters = 6) {
  percepts::SyntheticOptions o;
  o.rows = rows;
  o.clusters = clusters;
  o.seed = seed;
  return percepts::synthetic_windows(o);
}

// True when edges are n - 1 edges that connect all n rows.
bool spans(size_t n, const std::vector<MstEdge>& edges) {
  if (edges.size() + 1 != n) return false;
  percepts::detail::UnionFind uf(n);
  size_t joins = 0;
  for (const auto& e : edges) {
    if (e.u >= n || e.v >= n) return false;
    const uint32_t a = uf.find(e.u), b = uf.find(e.v);
    if (a != b) uf.parent[b] = a, ++joins;
  }
  return joins + 1 == n;
}

std::set<std::pair<uint32_t, uint32_t>> pairs_of(const std::vector<MstEdge>& edges) {
  std::set<std::pair<uint32_t, uint32_t>> s;
  for (const auto& e : edges) s.insert({std::min(e.u, e.v), std::max(e.u, e.v)});
  return s;
}

std::vector<double> sorted_weights(const std::vector<MstEdge>& edges) {
  std::vector<double> w;
  for (const auto& e : edges) w.push_back(e.weight);
  std::sort(w.begin(), w.end());
  return w;
}

// Texture-only rows (T = 2: the distance is L1 in the plane) in groups of `per` rows around
// centres `gap` apart, far more than a group's spread: a kNN graph with k < per holds no edge
// between groups.
FeatureSet far_groups(int groups, int per, double gap, uint64_t seed) {
  FeatureSet s;
  s.hist_bins = 10000;
  s.texture_dims = 2;
  s.window_pixels = 225;
  util::Rng rng(seed);
  for (int g = 0; g < groups; ++g)
    for (int i = 0; i < per; ++i) {
      s.hist_indptr.push_back(0);
      s.texture.push_back(static_cast<float>(1.0 + g * gap + rng.uniform()));
      s.texture.push_back(static_cast<float>(1.0 + (g % 2) * gap + rng.uniform()));
    }
  return s;
}

}  // namespace

TEST(ApproxMst, EqualsExactWhenTheGraphIsComplete) {
  for (uint64_t seed : {1, 2, 3}) {
    const FeatureSet s = windows(240 + 31 * seed, seed);
    const auto exact = percepts::minimum_spanning_tree(s);
    percepts::ApproxMstOptions a;
    a.k = static_cast<int>(s.rows()) - 1;
    a.checks = 1 << 20;  // every leaf: the exact kNN, every pair
    a.seed = seed;
    const auto approx = percepts::approximate_spanning_tree(s, {}, a);
    EXPECT_TRUE(spans(s.rows(), approx.edges));
    EXPECT_NEAR(approx.total_weight, exact.total_weight, 1e-9 * exact.total_weight) << "seed " << seed;
    EXPECT_EQ(sorted_weights(approx.edges), sorted_weights(exact.edges));
    const auto w = sorted_weights(exact.edges);
    if (std::adjacent_find(w.begin(), w.end()) == w.end()) {  // no tied weights: one MST
      EXPECT_EQ(pairs_of(approx.edges), pairs_of(exact.edges)) << "seed " << seed;
    }
    EXPECT_EQ(approx.stats.knn_pieces, 1u);
  }
}

// The bound stated in docs/percepts.md: the default options (k 10, 8 leaves) give a tree at most
// 1% heavier than the exact one, and percepts of the default condensed cut with an adjusted
// Rand index of at least 0.95 against the exact tree's.
TEST(ApproxMst, WithinTheBoundOnSyntheticWindows) {
  for (uint64_t seed : {4, 5}) {
    std::vector<int> truth;
    percepts::SyntheticOptions o;
    o.rows = 6000;
    o.clusters = 10;
    o.seed = seed;
    const FeatureSet s = percepts::synthetic_windows(o, &truth);
    const auto exact = percepts::minimum_spanning_tree(s);
    const auto approx = percepts::approximate_spanning_tree(s);
    ASSERT_TRUE(spans(s.rows(), approx.edges));
    EXPECT_GE(approx.total_weight, exact.total_weight * (1 - 1e-12));  // never below the minimum
    EXPECT_LE(approx.total_weight, exact.total_weight * 1.01) << "seed " << seed;
    const percepts::ClusterOptions co;
    const auto le = percepts::cluster_percepts(s, exact, co), la = percepts::cluster_percepts(s, approx, co);
    EXPECT_GE(percepts::adjusted_rand_index(le.labels, la.labels), 0.95) << "seed " << seed;
    EXPECT_LT(approx.stats.knn_exact, s.rows() * (s.rows() - 1) / 8);  // far fewer than all pairs
  }
}

TEST(ApproxMst, SpanningTreeWhenTheKnnGraphFallsApart) {
  const int groups = 5, per = 30;
  const FeatureSet s = far_groups(groups, per, 100.0, 7);
  percepts::ApproxMstOptions a;
  a.k = 4;
  a.leaf_size = 8;
  a.window = 0;  // neighbouring rows would link the groups' last and first rows
  const auto approx = percepts::approximate_spanning_tree(s, {}, a);
  EXPECT_GE(approx.stats.knn_pieces, static_cast<uint64_t>(groups));
  ASSERT_TRUE(spans(s.rows(), approx.edges));
  // The pieces are joined by their exact nearest pairs: the links between groups are the
  // exact tree's (the groups' longest edges), the whole tree close to it.
  const auto exact = percepts::minimum_spanning_tree(s);
  const auto we = sorted_weights(exact.edges), wa = sorted_weights(approx.edges);
  for (int i = 1; i < groups; ++i) EXPECT_DOUBLE_EQ(wa[wa.size() - i], we[we.size() - i]);
  EXPECT_LE(approx.total_weight, exact.total_weight * 1.05);
}

TEST(ApproxMst, DeterministicForASeedWhateverTheThreads) {
  const FeatureSet s = windows(3000, 8);
  percepts::MstOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const auto a = percepts::approximate_spanning_tree(s, one), b = percepts::approximate_spanning_tree(s, two);
  auto listed = [](const percepts::Mst& t) {  // the edges in order, bit for bit
    std::vector<std::tuple<uint32_t, uint32_t, double>> out;
    for (const auto& e : t.edges) out.emplace_back(e.u, e.v, e.weight);
    return out;
  };
  EXPECT_EQ(listed(a), listed(b));
  EXPECT_EQ(a.total_weight, b.total_weight);
}

// An in-process stand-in for build-model's MPI exchange (KnnShare), one thread a part: each
// part's block of rows is copied into every part's lists and the counts are summed, between two
// barriers as MPI_Allgatherv would.
class Board {
 public:
  explicit Board(int parts) : parts_(parts) {}
  void exchange(int part, std::vector<uint32_t>& nbr, std::vector<double>& dist, std::vector<uint8_t>& fresh, int k,
                std::array<uint64_t, 2>& sums) {
    const size_t n = nbr.size() / static_cast<size_t>(k);
    const auto [first, last] = percepts::share_rows(n, part, parts_);
    const auto b = static_cast<std::ptrdiff_t>(first * k), e = static_cast<std::ptrdiff_t>(last * k);
    std::unique_lock<std::mutex> lock(m_);
    if (arrived_ == 0) nbr_.resize(nbr.size()), dist_.resize(dist.size()), fresh_.resize(fresh.size()), sums_ = {0, 0};
    std::copy(nbr.begin() + b, nbr.begin() + e, nbr_.begin() + b);
    std::copy(dist.begin() + b, dist.begin() + e, dist_.begin() + b);
    std::copy(fresh.begin() + b, fresh.begin() + e, fresh_.begin() + b);
    sums_[0] += sums[0], sums_[1] += sums[1];
    wait_all(lock);
    nbr = nbr_, dist = dist_, fresh = fresh_, sums = sums_;
    ++exchanges_[part];
    wait_all(lock);  // nobody writes the next round before every part has read this one
  }
  std::map<int, int> exchanges_;

 private:
  void wait_all(std::unique_lock<std::mutex>& lock) {
    const uint64_t generation = generation_;
    if (++arrived_ == parts_) {
      arrived_ = 0;
      ++generation_;
      cv_.notify_all();
    } else {
      cv_.wait(lock, [&] { return generation_ != generation; });
    }
  }
  int parts_, arrived_ = 0;
  uint64_t generation_ = 0;
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<uint32_t> nbr_;
  std::vector<double> dist_;
  std::vector<uint8_t> fresh_;
  std::array<uint64_t, 2> sums_{};
};

TEST(ApproxMst, PartsSharingTheGraphGiveTheTreeOfOneProcess) {
  const FeatureSet s = windows(3000, 8);
  percepts::ApproxMstOptions plain;
  plain.grid_cols = 40;
  const auto one = percepts::approximate_spanning_tree(s, {}, plain);
  ASSERT_TRUE(spans(s.rows(), one.edges));
  for (int parts : {2, 3}) {
    Board board(parts);
    std::vector<percepts::KnnShare> shares(static_cast<size_t>(parts));
    std::vector<percepts::Mst> trees(static_cast<size_t>(parts));
    std::vector<int> released(static_cast<size_t>(parts), 0);
    std::vector<std::thread> pool;
    for (int p = 0; p < parts; ++p) {
      auto& sh = shares[static_cast<size_t>(p)];
      sh.part = p;
      sh.parts = parts;
      sh.exchange = [&board, p](auto& nbr, auto& dist, auto& fresh, int k, auto& sums) {
        board.exchange(p, nbr, dist, fresh, k, sums);
      };
      sh.release = [&released, p] { ++released[static_cast<size_t>(p)]; };
      pool.emplace_back([&, p] {
        percepts::ApproxMstOptions a = plain;
        a.share = &shares[static_cast<size_t>(p)];
        percepts::MstOptions o;
        o.threads = 1 + p % 2;  // neither the threads nor the parts change the graph
        trees[static_cast<size_t>(p)] = percepts::approximate_spanning_tree(s, o, a);
      });
    }
    for (auto& t : pool) t.join();
    const auto& t0 = trees[0];
    ASSERT_EQ(t0.edges.size(), one.edges.size()) << parts << " parts";
    for (size_t i = 0; i < one.edges.size(); ++i) {
      ASSERT_EQ(t0.edges[i].u, one.edges[i].u) << i;
      ASSERT_EQ(t0.edges[i].v, one.edges[i].v) << i;
      ASSERT_EQ(t0.edges[i].weight, one.edges[i].weight) << i;
    }
    EXPECT_EQ(t0.total_weight, one.total_weight);
    EXPECT_EQ(t0.stats.knn_exact, one.stats.knn_exact) << "the parts' distances sum to one process's";
    EXPECT_EQ(t0.stats.knn_pieces, one.stats.knn_pieces);
    for (int p = 0; p < parts; ++p) {
      EXPECT_EQ(released[static_cast<size_t>(p)], 1) << "part " << p;
      EXPECT_GE(board.exchanges_[p], 2) << "the tree's lists and at least one NN-descent round";
      EXPECT_EQ(board.exchanges_[p], board.exchanges_[0]) << "every part stops at the same round";
      if (p > 0) {
        EXPECT_TRUE(trees[static_cast<size_t>(p)].edges.empty()) << "a helper builds no tree";
        EXPECT_EQ(trees[static_cast<size_t>(p)].stats.knn_exact, one.stats.knn_exact);
      }
    }
  }
  // The blocks cover every row once, in order, sizes within one.
  for (size_t n : {0, 1, 7, 3000}) {
    size_t next = 0;
    for (int p = 0; p < 3; ++p) {
      const auto [first, last] = percepts::share_rows(n, p, 3);
      EXPECT_EQ(first, next);
      EXPECT_LE(last - first, n / 3 + 1);
      next = last;
    }
    EXPECT_EQ(next, n);
  }
  percepts::KnnShare bad;
  bad.parts = 2;  // two parts and no exchange
  percepts::ApproxMstOptions a;
  a.share = &bad;
  EXPECT_THROW(percepts::approximate_spanning_tree(s, {}, a), util::InputError);
  bad.part = 2;
  EXPECT_THROW(bad.Check(), util::InputError);
}

TEST(ApproxMst, TinySets) {
  for (size_t n : {1, 2, 3}) {
    const FeatureSet s = far_groups(1, static_cast<int>(n), 1.0, 9);
    const auto t = percepts::approximate_spanning_tree(s);
    EXPECT_EQ(t.edges.size(), n - 1);
    EXPECT_TRUE(spans(n, t.edges));
  }
}

TEST(ApproxMst, BadOptionsRefused) {
  const FeatureSet s = windows(200, 10);
  auto refused = [&](auto change) {
    percepts::MstOptions o;
    percepts::ApproxMstOptions a;
    change(o, a);
    EXPECT_THROW(percepts::approximate_spanning_tree(s, o, a), util::InputError);
  };
  refused([](auto&, auto& a) { a.k = 0; });
  refused([](auto&, auto& a) { a.checks = 0; });
  refused([](auto&, auto& a) { a.branching = 1; });
  refused([](auto&, auto& a) { a.leaf_size = 0; });
  refused([](auto&, auto& a) { a.window = -1; });
  refused([](auto&, auto& a) { a.rounds = -1; });
  refused([](auto& o, auto&) { o.core_k = 5; });  // mutual reachability needs the exact tree
  refused([](auto& o, auto&) { o.threads = 0; });
  const std::vector<MstEdge> forest;
  refused([&](auto& o, auto&) { o.forced = &forest; });
  EXPECT_THROW(percepts::check_mst_method("fast", "--mst"), util::InputError);
  EXPECT_THROW(percepts::spanning_tree(s, "fast"), util::InputError);
  EXPECT_FALSE(percepts::approx_chosen("exact", 10 * percepts::kAutoExactRows));
  EXPECT_TRUE(percepts::approx_chosen("approx", 10));
  EXPECT_FALSE(percepts::approx_chosen("auto", percepts::kAutoExactRows));
  EXPECT_TRUE(percepts::approx_chosen("auto", percepts::kAutoExactRows + 1));
}

TEST(AdjustedRandIndex, KnownValues) {
  EXPECT_DOUBLE_EQ(percepts::adjusted_rand_index({1, 1, 2, 2, 0}, {1, 1, 2, 2, 0}), 1.0);
  EXPECT_DOUBLE_EQ(percepts::adjusted_rand_index({1, 1, 2, 2, 0}, {5, 5, 3, 3, 4}), 1.0);  // names do not matter
  // Two classes of three against three pairs: (2 - 1.2) / (4.5 - 1.2).
  EXPECT_NEAR(percepts::adjusted_rand_index({0, 0, 0, 1, 1, 1}, {0, 0, 1, 1, 2, 2}), 0.8 / 3.3, 1e-12);
  EXPECT_DOUBLE_EQ(percepts::adjusted_rand_index({3, 3, 3}, {1, 1, 1}), 1.0);
  EXPECT_LT(percepts::adjusted_rand_index({1, 1, 2, 2}, {1, 2, 1, 2}), 0.0);  // worse than chance
  EXPECT_THROW(percepts::adjusted_rand_index({1, 2}, {1}), util::InputError);
}

TEST(ApproxMst, AStopRequestEndsTheTreeTheCutAndTheJoinWithInterrupted) {
  percepts::SyntheticOptions so;
  so.rows = 2400;
  so.clusters = 4;
  so.noise_share = 0.3;
  so.seed = 5;
  const FeatureSet s = percepts::synthetic_windows(so);
  percepts::ClusterOptions co;
  co.min_cluster_size = 0.02;
  co.join = "none";
  const percepts::Mst exact = percepts::minimum_spanning_tree(s);
  percepts::Clustering cores = percepts::cut_tree(s.rows(), exact.edges, co);
  co.join = "nearest-core";
  ASSERT_GT(std::count(cores.labels.begin(), cores.labels.end(), 0), 100) << "rows outside the cores to join";
  util::install_stop_handlers();
  std::raise(SIGINT);  // Ctrl-C before the long loops: the flag is set
  auto interrupted = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << what << ": no error";
    } catch (const util::Interrupted& e) {
      EXPECT_EQ(e.signal(), SIGINT) << what;
      EXPECT_EQ(util::exit_code_for(e), 130) << what;
    }
  };
  interrupted([&] { percepts::approximate_spanning_tree(s); }, "approximate MST");
  for (const char* rule : {"condensed", "longest-edges"}) {
    percepts::ClusterOptions cut = co;
    cut.rule = rule;
    cut.clusters = 4;
    interrupted([&] { percepts::cut_tree(s.rows(), exact.edges, cut); }, rule);
  }
  for (const char* search : {"exact", "tree"}) {
    co.join_search = search;
    percepts::Clustering cl = cores;
    interrupted([&] { percepts::join_cores(s, cl, co); }, search);
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  util::clear_stop();
  EXPECT_NO_THROW(percepts::approximate_spanning_tree(s)) << "a cleared stop lets it run";
  EXPECT_EQ(percepts::cut_tree(s.rows(), exact.edges, co).labels, cores.labels) << "a cleared stop lets the cut run";
}

// The exact Prim and its core distances stop on a stop request too: every thread leaves at the
// same synchronised step (1 and 2 threads), with util::Interrupted; cleared, the tree is whole.
TEST(ApproxMst, AStopRequestEndsTheExactTreeWithInterrupted) {
  percepts::SyntheticOptions so;
  so.rows = 1500;
  so.clusters = 3;
  so.seed = 9;
  const FeatureSet s = percepts::synthetic_windows(so);
  util::install_stop_handlers();
  std::raise(SIGTERM);
  for (int threads : {1, 2})
    for (int core_k : {0, 4}) {
      percepts::MstOptions o;
      o.threads = threads;
      o.core_k = core_k;
      try {
        percepts::minimum_spanning_tree(s, o);
        ADD_FAILURE() << threads << " threads, core_k " << core_k << ": no error";
      } catch (const util::Interrupted& e) {
        EXPECT_EQ(e.signal(), SIGTERM);
        EXPECT_EQ(util::exit_code_for(e), 143);
        EXPECT_NE(std::string(e.what()).find(core_k ? "core distances" : "exact MST"), std::string::npos) << e.what();
      }
    }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  util::clear_stop();
  const percepts::Mst whole = percepts::minimum_spanning_tree(s);
  EXPECT_EQ(whole.edges.size(), s.rows() - 1);
}
