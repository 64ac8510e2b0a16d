// MST against a brute-force Prim, the two cut rules on constructed clusters, the join rule
// against brute force, the percept table.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>

#include <opencv2/imgcodecs.hpp>

#include "features/extract.hpp"
#include "features/distance.hpp"
#include "features/feature_set.hpp"
#include "percepts/bounds.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "percepts/synthetic.hpp"
#include "percepts/table.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using features::FeatureSet;
using percepts::MstEdge;

namespace {

// O(n^2) Prim on features::distance (optionally mutual reachability); returns edges.
std::vector<MstEdge> brute_prim(const FeatureSet& s, const std::vector<double>& core = {}) {
  const size_t n = s.rows();
  std::vector<double> best(n, std::numeric_limits<double>::infinity());
  std::vector<uint32_t> parent(n, 0);
  std::vector<bool> in(n, false);
  std::vector<MstEdge> edges;
  size_t u = 0;
  in[0] = true;
  for (size_t it = 1; it < n; ++it) {
    for (size_t v = 0; v < n; ++v) {
      if (in[v]) continue;
      double d = features::distance(s, u, s, v);
      if (!core.empty()) d = std::max(d, std::max(core[u], core[v]));
      if (d < best[v]) best[v] = d, parent[v] = static_cast<uint32_t>(u);
    }
    size_t next = n;
    for (size_t v = 0; v < n; ++v)
      if (!in[v] && (next == n || best[v] < best[next])) next = v;
    in[next] = true;
    edges.push_back({parent[next], static_cast<uint32_t>(next), best[next]});
    u = next;
  }
  return edges;
}

double total(const std::vector<MstEdge>& e) {
  double t = 0;
  for (const auto& x : e) t += x.weight;
  return t;
}

std::set<std::pair<uint32_t, uint32_t>> edge_set(const std::vector<MstEdge>& e) {
  std::set<std::pair<uint32_t, uint32_t>> s;
  for (const auto& x : e) s.insert({std::min(x.u, x.v), std::max(x.u, x.v)});
  return s;
}

FeatureSet random_set(size_t rows, uint64_t seed, double noise = 0.2) {
  percepts::SyntheticOptions o;
  o.rows = rows;
  o.clusters = 5;
  o.noise_share = noise;
  o.seed = seed;
  return percepts::synthetic_windows(o);
}

// Points in the plane (texture-only rows, T = 2; the distance is then L1 in the plane).
struct Plane {
  FeatureSet set;
  std::vector<int> truth;
  Plane() {
    set.hist_bins = 10000;
    set.texture_dims = 2;
    set.window_pixels = 225;
  }
  void add(double x, double y, int label) {
    set.hist_indptr.push_back(set.hist_indptr.back());
    set.texture.push_back(static_cast<float>(x + 20.0));  // texture values must be >= 0
    set.texture.push_back(static_cast<float>(y + 20.0));
    truth.push_back(label);
  }
  void blob(util::Rng& rng, double cx, double cy, double r, int count, int label) {
    for (int i = 0; i < count; ++i) add(cx + r * rng.normal(), cy + r * rng.normal(), label);
  }
};

// Share of blob `label` rows that got percept `p`, and purity of percept p w.r.t. label
// (among its rows that belong to some blob: noise rows near a blob may join its core).
std::pair<double, double> overlap(const std::vector<int>& truth, const std::vector<int>& labels, int label, int p) {
  size_t in_class = 0, in_p = 0, both = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    in_class += truth[i] == label;
    in_p += labels[i] == p && truth[i] != 0;
    both += truth[i] == label && labels[i] == p;
  }
  return {in_class ? double(both) / in_class : 0.0, in_p ? double(both) / in_p : 0.0};
}

// The percept with most rows of class `label`.
int best_percept(const std::vector<int>& truth, const std::vector<int>& labels, int label, int clusters) {
  int best = 0;
  double cover = -1;
  for (int p = 1; p <= clusters; ++p) {
    const double c = overlap(truth, labels, label, p).first;
    if (c > cover) cover = c, best = p;
  }
  return best;
}

}  // namespace

TEST(Mst, MatchesBruteForcePrim) {
  for (uint64_t seed : {1, 2, 3}) {
    const FeatureSet s = random_set(260 + 37 * seed, seed);
    const auto ref = brute_prim(s);
    std::set<double> distinct;
    for (const auto& e : ref) distinct.insert(e.weight);
    for (int threads : {1, 2})
      for (bool filter : {true, false}) {
        percepts::MstOptions o;
        o.threads = threads;
        o.lower_bound_filter = filter;
        const auto mst = percepts::minimum_spanning_tree(s, o);
        ASSERT_EQ(mst.edges.size(), s.rows() - 1);
        EXPECT_NEAR(mst.total_weight, total(ref), 1e-9 * total(ref)) << "seed " << seed;
        if (distinct.size() == ref.size()) {
          EXPECT_EQ(edge_set(mst.edges), edge_set(ref));
        }
        if (filter) {
          EXPECT_LT(mst.stats.full_exact, mst.stats.pairs);
        } else {
          EXPECT_EQ(mst.stats.full_exact, mst.stats.pairs);
        }
      }
  }
}

TEST(Mst, ForcedForestOfASupersetGivesTheSubsetsMst) {
  // A leave-out fold: drop a run of rows (a held-out frame) and every 7th row; the superset's
  // MST restricted to the kept rows is a forest of their MST (cut property), and the tree grown
  // around it must equal brute-force Prim on the kept rows.
  for (uint64_t seed : {4, 5}) {
    const FeatureSet all = random_set(300 + 23 * seed, seed);
    const auto full = percepts::minimum_spanning_tree(all);
    std::vector<size_t> rows;
    std::vector<uint32_t> keep(all.rows(), percepts::kDropped);
    for (size_t r = 0; r < all.rows(); ++r)
      if (!(r >= 40 && r < 90) && r % 7 != 3) {
        keep[r] = static_cast<uint32_t>(rows.size());
        rows.push_back(r);
      }
    const FeatureSet sub = all.subset(rows);
    const auto forest = percepts::restricted_forest(full.edges, keep);
    EXPECT_LT(forest.size(), sub.rows() - 1);  // the drop cut the tree into pieces
    const auto ref = brute_prim(sub);
    std::set<double> distinct;
    for (const auto& e : ref) distinct.insert(e.weight);
    for (int threads : {1, 2}) {
      percepts::MstOptions o;
      o.threads = threads;
      o.forced = &forest;
      const auto mst = percepts::minimum_spanning_tree(sub, o);
      ASSERT_EQ(mst.edges.size(), sub.rows() - 1);
      EXPECT_NEAR(mst.total_weight, total(ref), 1e-9 * total(ref)) << "seed " << seed << " threads " << threads;
      if (distinct.size() == ref.size()) {
        EXPECT_EQ(edge_set(mst.edges), edge_set(ref));
      }
      // The forced pieces joined without a scan of their own: fewer pairs than a fresh Prim.
      EXPECT_LT(mst.stats.pairs, percepts::minimum_spanning_tree(sub).stats.pairs);
    }
  }
  // A cycle, an edge outside the set and mutual reachability are refused.
  const FeatureSet s = random_set(50, 9);
  std::vector<percepts::MstEdge> cyc{{0, 1, 1.0}, {1, 2, 1.0}, {2, 0, 1.0}};
  percepts::MstOptions o;
  o.forced = &cyc;
  EXPECT_THROW(percepts::minimum_spanning_tree(s, o), wmscene::util::InputError);
  std::vector<percepts::MstEdge> out_of_range{{0, 99, 1.0}};
  o.forced = &out_of_range;
  EXPECT_THROW(percepts::minimum_spanning_tree(s, o), wmscene::util::InputError);
  o.core_k = 3;
  EXPECT_THROW(percepts::minimum_spanning_tree(s, o), wmscene::util::InputError);
}

TEST(Mst, CoreDistancesMatchBruteForce) {
  const FeatureSet s = random_set(300, 11);
  for (int k : {1, 4, 10}) {
    const auto core = percepts::core_distances(s, k);
    for (size_t a = 0; a < s.rows(); a += 7) {
      std::vector<double> d;
      for (size_t b = 0; b < s.rows(); ++b)
        if (b != a) d.push_back(features::distance(s, a, s, b));
      std::nth_element(d.begin(), d.begin() + (k - 1), d.end());
      EXPECT_NEAR(core[a], d[k - 1], 1e-12) << "row " << a << " k " << k;
    }
  }
}

TEST(Mst, MutualReachabilityMatchesBruteForce) {
  const FeatureSet s = random_set(280, 5);
  percepts::MstOptions o;
  o.core_k = 5;
  const auto mst = percepts::minimum_spanning_tree(s, o);
  ASSERT_EQ(mst.core_distance.size(), s.rows());
  const auto ref = brute_prim(s, mst.core_distance);
  EXPECT_NEAR(mst.total_weight, total(ref), 1e-9 * total(ref));
  for (const auto& e : mst.edges)
    EXPECT_GE(e.weight, std::max(mst.core_distance[e.u], mst.core_distance[e.v]));
}

TEST(Mst, DeterministicAcrossThreads) {
  const FeatureSet s = random_set(900, 9);
  percepts::MstOptions one, two;
  one.threads = 1;
  const auto a = percepts::minimum_spanning_tree(s, one), b = percepts::minimum_spanning_tree(s, two);
  ASSERT_EQ(a.edges.size(), b.edges.size());
  for (size_t i = 0; i < a.edges.size(); ++i) {
    EXPECT_EQ(a.edges[i].u, b.edges[i].u);
    EXPECT_EQ(a.edges[i].v, b.edges[i].v);
    EXPECT_EQ(a.edges[i].weight, b.edges[i].weight);
  }
}

TEST(Mst, HalfRoundingWithinItsStatedError) {
  util::Rng rng(21);
  for (int i = 0; i < 20000; ++i) {
    const float x = static_cast<float>(i % 4 == 0 ? rng.uniform(0, 1e-4) : rng.uniform(0, 300));
    const float y = percepts::detail::half_to_float(percepts::detail::float_to_half(x));
    EXPECT_LE(std::fabs(double(y) - x), std::ldexp(1.0, -11) * x + std::ldexp(1.0, -25)) << x;
  }
  EXPECT_EQ(percepts::detail::half_to_float(percepts::detail::float_to_half(1.0f)), 1.0f);
  EXPECT_EQ(percepts::detail::half_to_float(percepts::detail::float_to_half(225.0f)), 225.0f);
}

// The vector conversion of this build (AVX-512, F16C or the scalar loop) against the scalar one
// on every finite half.
TEST(Mst, VectorHalfLoadEqualsScalarOnEveryHalf) {
  uint16_t h[percepts::detail::kLanes];
  size_t checked = 0;
  for (uint32_t base = 0; base < 65536; base += percepts::detail::kLanes) {
    for (int l = 0; l < percepts::detail::kLanes; ++l) h[l] = static_cast<uint16_t>(base + l);
    const percepts::detail::Lanes16 v = percepts::detail::load16h(h);
    for (int l = 0; l < percepts::detail::kLanes; ++l) {
      if (((h[l] >> 10) & 0x1f) == 0x1f) continue;  // inf / NaN: not in a bound's range
      const float want = percepts::detail::half_to_float(h[l]);
      ASSERT_EQ(std::memcmp(&v[l], &want, sizeof want), 0) << "half " << h[l];
      ++checked;
    }
  }
  EXPECT_EQ(checked, 65536u - 2 * 1024);
}

TEST(Mst, HalfColumnBoundIsALowerBound) {
  // The half-precision bound against the exact distance on every pair of a random set.
  const FeatureSet s = random_set(400, 17);
  const auto sum = percepts::summarise(s, 32, 16);
  std::vector<uint32_t> rows(s.rows());
  for (size_t i = 0; i < rows.size(); ++i) rows[i] = static_cast<uint32_t>(i);
  percepts::detail::HalfColumns cols;
  cols.fill(sum, rows, nullptr, s.window_pixels);
  const int G = sum.hist_groups, Gt = sum.texture_groups;
  float lb[16], tlb[16];
  size_t tight = 0;
  for (size_t a = 0; a < s.rows(); a += 3)
    for (size_t base = 0; base < s.rows(); base += 16) {
      percepts::detail::lane_bounds_half(cols.block(base), &cols.slack[base], &sum.hist_norm[a * G],
                                         &sum.texture_sum[a * Gt], G, Gt, 1.0f / s.window_pixels, lb, tlb);
      for (size_t l = 0; l < 16 && base + l < s.rows(); ++l) {
        const size_t b = base + l;
        const double d = features::distance(s, a, s, b);
        ASSERT_LE(lb[l], d) << a << " " << b;
        percepts::ExactDistance ex(s, sum.sq_norm);
        ex.load(a);
        ASSERT_LE(tlb[l], ex.texture(b)) << a << " " << b;
        tight += lb[l] > 0.5 * d;
      }
    }
  EXPECT_GT(tight, 0u);  // the bound is not trivially zero
}

TEST(Mst, RejectsBadOptions) {
  const FeatureSet s = random_set(50, 1);
  percepts::MstOptions o;
  o.threads = 0;
  EXPECT_THROW(percepts::minimum_spanning_tree(s, o), util::InputError);
  o = {};
  o.core_k = 50;
  EXPECT_THROW(percepts::minimum_spanning_tree(s, o), util::InputError);
}

TEST(Cluster, CondensedFindsThreeBlobsAmongNoise) {
  util::Rng rng(3);
  Plane p;
  p.blob(rng, 0.0, 0.0, 0.4, 100, 1);
  p.blob(rng, 5.0, 0.0, 0.4, 80, 2);
  p.blob(rng, 0.0, 6.0, 0.4, 60, 3);
  for (int i = 0; i < 25; ++i) p.add(rng.uniform(-4, 10), rng.uniform(-4, 10), 0);
  const auto mst = percepts::minimum_spanning_tree(p.set);
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.15;
  o.join = "none";
  const auto cl = percepts::cluster_percepts(p.set, mst, o);
  ASSERT_EQ(cl.clusters, 3);
  for (int label = 1; label <= 3; ++label) {
    const int pc = best_percept(p.truth, cl.labels, label, cl.clusters);
    const auto [cover, purity] = overlap(p.truth, cl.labels, label, pc);
    EXPECT_GE(cover, 0.9) << "blob " << label;
    EXPECT_GE(purity, 0.9) << "blob " << label;
  }
  // Sizes descending, labels 1..3.
  EXPECT_GE(cl.core_size[0], cl.core_size[1]);
  EXPECT_GE(cl.core_size[1], cl.core_size[2]);
  // The paper's plain cut with K = 3 only sheds noise points here.
  percepts::ClusterOptions plain;
  plain.rule = "longest-edges";
  plain.clusters = 3;
  const auto cut = percepts::cluster_percepts(p.set, mst, plain);
  EXPECT_EQ(cut.clusters, 3);
  EXPECT_GT(cut.core_size[0], 200u);
}

TEST(Cluster, LongestEdgesRecoversSeparatedBlobsExactly) {
  util::Rng rng(4);
  Plane p;
  p.blob(rng, 0.0, 0.0, 0.4, 50, 1);
  p.blob(rng, 10.0, 0.0, 0.4, 40, 2);
  p.blob(rng, 0.0, 10.0, 0.4, 30, 3);
  const auto mst = percepts::minimum_spanning_tree(p.set);
  percepts::ClusterOptions o;
  o.rule = "longest-edges";
  o.clusters = 3;
  const auto cl = percepts::cluster_percepts(p.set, mst, o);
  ASSERT_EQ(cl.clusters, 3);
  for (size_t i = 0; i < p.truth.size(); ++i) EXPECT_EQ(cl.labels[i], p.truth[i]);  // sizes 50 > 40 > 30
}

TEST(Cluster, ChainedPairSplitByCondensedNotByLongestEdges) {
  util::Rng rng(5);
  Plane p;
  p.blob(rng, 0.0, 0.0, 0.3, 120, 1);
  p.blob(rng, 4.0, 0.0, 0.3, 120, 2);
  // A thin chain from one blob to the other, spaced wider than the blobs' inner spacing.
  for (int i = 1; i < 20; ++i) p.add(4.0 * i / 20.0, 0.0, 0);
  p.add(20.0, 20.0, 0);  // one outlier
  p.add(-15.0, 12.0, 0); // and another
  const auto mst = percepts::minimum_spanning_tree(p.set);
  percepts::ClusterOptions plain;
  plain.rule = "longest-edges";
  plain.clusters = 2;
  const auto cut = percepts::cluster_percepts(p.set, mst, plain);
  const auto [cover_a, purity_a] = overlap(p.truth, cut.labels, 1, 1);
  EXPECT_LT(purity_a, 0.6) << "the plain cut should keep both blobs together";
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.2;
  o.join = "none";
  const auto cl = percepts::cluster_percepts(p.set, mst, o);
  ASSERT_EQ(cl.clusters, 2);
  for (int label = 1; label <= 2; ++label) {
    const int pc = best_percept(p.truth, cl.labels, label, cl.clusters);
    const auto [cover, purity] = overlap(p.truth, cl.labels, label, pc);
    EXPECT_GE(cover, 0.8) << "blob " << label;
    EXPECT_EQ(purity, 1.0) << "blob " << label;
  }
}

TEST(Cluster, JoinRuleMatchesBruteForce) {
  const FeatureSet s = random_set(1500, 21, 0.2);
  const auto mst = percepts::minimum_spanning_tree(s);
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.03;
  o.join = "none";
  const auto cores = percepts::cluster_percepts(s, mst, o);
  ASSERT_GE(cores.clusters, 2);
  for (double factor : {1.0, 1.5, 3.0, 1e9}) {
    percepts::ClusterOptions j = o;
    j.join = "nearest-core";
    j.join_factor = factor;
    const auto cl = percepts::cluster_percepts(s, mst, j);
    size_t joined = 0;
    for (size_t r = 0; r < s.rows(); ++r) {
      if (cores.labels[r] > 0) {
        EXPECT_EQ(cl.labels[r], cores.labels[r]);
        continue;
      }
      double best = std::numeric_limits<double>::infinity();
      size_t q = 0;
      for (size_t c = 0; c < s.rows(); ++c)
        if (cores.labels[c] > 0) {
          const double d = features::distance(s, r, s, c);
          if (d < best) best = d, q = c;
        }
      const int want = best <= factor * cores.core_scale[cores.labels[q] - 1] ? cores.labels[q] : 0;
      EXPECT_EQ(cl.labels[r], want) << "row " << r << " factor " << factor;
      joined += want > 0;
    }
    EXPECT_EQ(cl.joined, joined);
    if (factor == 1.0) {
      EXPECT_EQ(joined, 0u) << "by the MST property nothing is that close to a core";
    }
    if (factor == 1e9) {
      EXPECT_EQ(joined, static_cast<size_t>(std::count(cores.labels.begin(), cores.labels.end(), 0)));
    }
  }
}

TEST(Cluster, DeterministicAndRejectsBadOptions) {
  const FeatureSet s = random_set(800, 8);
  const auto mst = percepts::minimum_spanning_tree(s);
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.05;
  const auto a = percepts::cluster_percepts(s, mst, o), b = percepts::cluster_percepts(s, mst, o);
  EXPECT_EQ(a.labels, b.labels);
  o.rule = "kmeans";
  EXPECT_THROW(percepts::cut_tree(s.rows(), mst.edges, o), util::InputError);
  o = {};
  o.min_cluster_size = 0.0;
  EXPECT_THROW(percepts::cut_tree(s.rows(), mst.edges, o), util::InputError);
  o = {};
  o.rule = "longest-edges";
  EXPECT_THROW(percepts::cut_tree(s.rows(), mst.edges, o), util::InputError);  // clusters unset
  o.clusters = 2;
  auto broken = mst.edges;
  broken.pop_back();
  EXPECT_THROW(percepts::cut_tree(s.rows(), broken, o), util::InputError);
}

TEST(Table, SizesFramesColoursAndExemplar) {
  const FeatureSet s = random_set(400, 13);
  const auto mst = percepts::minimum_spanning_tree(s);
  percepts::ClusterOptions o;
  o.min_cluster_size = 0.05;
  const auto cl = percepts::cluster_percepts(s, mst, o);
  std::vector<int> frame(s.rows());
  std::vector<std::array<float, 3>> bgr(s.rows());
  for (size_t r = 0; r < s.rows(); ++r) {
    frame[r] = static_cast<int>(r / 100);
    bgr[r] = {float(r % 7), float(r % 11), 100.0f};
  }
  const auto table = percepts::percept_table(s, cl.labels, frame, bgr);
  ASSERT_EQ(static_cast<int>(table.size()), cl.clusters);
  for (const auto& p : table) {
    size_t size = 0;
    std::set<int> frames;
    double b = 0;
    for (size_t r = 0; r < s.rows(); ++r)
      if (cl.labels[r] == p.id) ++size, frames.insert(frame[r]), b += bgr[r][0];
    EXPECT_EQ(p.size, static_cast<int64_t>(size));
    EXPECT_EQ(p.frames, std::vector<int32_t>(frames.begin(), frames.end()));
    EXPECT_EQ(p.bgr[0], static_cast<uint8_t>(std::lround(b / size)));
    EXPECT_EQ(p.bgr[2], 100);
    EXPECT_EQ(p.name, percepts::default_percept_name(p.id));
    ASSERT_GE(p.exemplar, 0);
    EXPECT_EQ(cl.labels[static_cast<size_t>(p.exemplar)], p.id);
  }
  EXPECT_THROW(percepts::percept_table(s, std::vector<int>(3, 0), frame, bgr), util::InputError);
}

// Real frames: the bound filter gives the same tree as the plain Prim and skips most pairs.
TEST(Mst, RealFramesFilterExactAndSelective) {
  const std::string dir = WMSCENE_SOURCE_DIR "/../shared/data/rtabmap-hallway/lap1/";
  FeatureSet s;
  bool first = true;
  for (const char* name : {"01.jpg", "02.jpg"}) {
    const cv::Mat img = cv::imread(dir + name);
    if (img.empty()) GTEST_SKIP() << "real frames not found in " << dir;
    const features::FeatureParams paper;  // named: GCC 12 warns of a temporary's strings
    auto f = features::extract_scalar(img, paper);
    if (first) s = f.set, first = false;
    else s.append(f.set);
  }
  percepts::MstOptions plain;
  plain.lower_bound_filter = false;
  const auto a = percepts::minimum_spanning_tree(s), b = percepts::minimum_spanning_tree(s, plain);
  EXPECT_EQ(edge_set(a.edges), edge_set(b.edges));
  EXPECT_NEAR(a.total_weight, b.total_weight, 1e-12 * b.total_weight);
  EXPECT_LT(static_cast<double>(a.stats.full_exact), 0.05 * static_cast<double>(a.stats.pairs));
}
