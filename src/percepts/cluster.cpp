#include "percepts/cluster.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <numeric>
#include <thread>

#include "index/search_tree.hpp"
#include "percepts/bounds.hpp"
#include "percepts/union_find.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"

namespace wmscene::percepts {

using namespace detail;

void ClusterOptions::Check() const {
  util::require(rule == "condensed" || rule == "longest-edges", "ClusterOptions.rule",
                "must be 'condensed' or 'longest-edges', not '" + rule + "'");
  if (rule == "condensed")
    util::require(min_cluster_size > 0.0 && min_cluster_size <= 0.5, "ClusterOptions.min_cluster_size",
                  "must be a fraction in (0, 0.5]");
  util::require(min_cluster_rows >= 0 && min_cluster_rows <= 100000000, "--min-cluster-rows",
                "must be in 0..100000000 (0: --min-cluster-size decides)");
  util::require(select == "leaf" || select == "eom", "ClusterOptions.select",
                "must be 'leaf' or 'eom', not '" + select + "'");
  util::require(max_cluster_size > 0.0 && max_cluster_size <= 1.0, "ClusterOptions.max_cluster_size",
                "must be a fraction in (0, 1]");
  if (rule == "longest-edges") util::require(clusters >= 1, "ClusterOptions.clusters", "must be at least 1 for longest-edges");
  util::require(join == "nearest-core" || join == "gate" || join == "none", "ClusterOptions.join",
                "must be 'nearest-core', 'gate' or 'none', not '" + join + "'");
  util::require(unassigned >= 0.0 && unassigned < 1.0, "ClusterOptions.unassigned", "must be a fraction in [0, 1)");
  util::require(std::isfinite(epsilon) && epsilon >= 0.0, "ClusterOptions.epsilon", "must be a distance >= 0");
  if (epsilon > 0.0)
    util::require(rule == "condensed" && select == "leaf", "ClusterOptions.epsilon", "applies to the condensed cut with leaf selection");
  util::require(std::isfinite(join_factor) && join_factor > 0.0, "ClusterOptions.join_factor", "must be positive");
  util::require(threads >= 1 && threads <= 256, "ClusterOptions.threads", "must be in 1..256");
  util::require(join_search == "exact" || join_search == "tree" || join_search == "auto", "ClusterOptions.join_search",
                "must be 'exact', 'tree' or 'auto', not '" + join_search + "'");
  util::require(join_checks >= 1 && join_checks <= 100000, "ClusterOptions.join_checks", "must be in 1..100000");
}

namespace {

std::vector<MstEdge> sorted_edges(size_t n, const std::vector<MstEdge>& edges) {
  util::require(n >= 1, "cut_tree", "needs at least one row");
  util::require(edges.size() == n - 1, "cut_tree", "a spanning tree of " + std::to_string(n) + " rows has " +
                                                       std::to_string(n - 1) + " edges, not " + std::to_string(edges.size()));
  std::vector<MstEdge> e = edges;
  for (auto& x : e) {
    util::require(x.u < n && x.v < n && x.u != x.v, "cut_tree", "edge row out of range");
    util::require(std::isfinite(x.weight), "cut_tree", "edge weight is not finite");
    if (x.u > x.v) std::swap(x.u, x.v);
  }
  std::sort(e.begin(), e.end(), edge_before);
  return e;
}

// Groups of rows -> labels 1..P by size (descending), ties by smallest row.
void assign_labels(std::vector<std::vector<uint32_t>> groups, std::vector<double> scale, std::vector<double> birth,
                   Clustering& out) {
  for (auto& g : groups) std::sort(g.begin(), g.end());
  std::vector<size_t> order(groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (groups[a].size() != groups[b].size()) return groups[a].size() > groups[b].size();
    return groups[a].front() < groups[b].front();
  });
  out.clusters = static_cast<int>(groups.size());
  for (size_t k = 0; k < order.size(); ++k) {
    for (uint32_t r : groups[order[k]]) out.labels[r] = static_cast<int>(k + 1);
    out.core_size.push_back(groups[order[k]].size());
    out.core_scale.push_back(scale[order[k]]);
    out.birth.push_back(birth[order[k]]);
  }
}

}  // namespace

namespace {
// Between the stages of the cut and the join (each is seconds at 1M rows, not minutes).
void throw_if_stopped(const char* stage) {
  if (util::stop_requested())
    throw util::Interrupted(std::string("percepts: ") + stage + " stopped by a signal; no percepts were made",
                            util::stop_signal());
}
}  // namespace

Clustering cut_tree(size_t n, const std::vector<MstEdge>& edges, const ClusterOptions& options) {
  options.Check();
  throw_if_stopped("the cut");
  const std::vector<MstEdge> e = sorted_edges(n, edges);
  throw_if_stopped("the cut");
  Clustering out;
  out.labels.assign(n, 0);
  if (options.rule == "longest-edges") {
    util::require(static_cast<size_t>(options.clusters) <= n, "ClusterOptions.clusters",
                  "exceeds the number of rows (" + std::to_string(n) + ")");
    UnionFind uf(n);
    std::vector<double> scale_of(n, 0.0);
    for (size_t i = 0; i + options.clusters < n; ++i) {
      const uint32_t a = uf.find(e[i].u), b = uf.find(e[i].v);
      uf.parent[b] = a;
      scale_of[a] = std::max(e[i].weight, std::max(scale_of[a], scale_of[b]));
    }
    std::vector<int> group_of(n, -1);
    std::vector<std::vector<uint32_t>> groups;
    std::vector<double> scale, birth;
    for (uint32_t r = 0; r < n; ++r) {
      const uint32_t root = uf.find(r);
      if (group_of[root] < 0) {
        group_of[root] = static_cast<int>(groups.size());
        groups.emplace_back();
        scale.push_back(scale_of[root]);
        birth.push_back(0.0);
      }
      groups[group_of[root]].push_back(r);
    }
    assign_labels(std::move(groups), std::move(scale), std::move(birth), out);
    return out;
  }

  // Single-linkage dendrogram: leaves 0..n-1, merge i is node n + i.
  const size_t nodes = 2 * n - 1;
  std::vector<uint32_t> left(nodes, kNone), right(nodes, kNone), size(nodes, 1);
  std::vector<double> height(nodes, 0.0);
  {
    UnionFind uf(n);
    std::vector<uint32_t> node_of(n);
    std::iota(node_of.begin(), node_of.end(), 0u);
    for (size_t i = 0; i < e.size(); ++i) {
      const uint32_t a = uf.find(e[i].u), b = uf.find(e[i].v);
      const uint32_t x = static_cast<uint32_t>(n + i);
      left[x] = node_of[a];
      right[x] = node_of[b];
      size[x] = size[left[x]] + size[right[x]];
      height[x] = e[i].weight;
      uf.parent[b] = a;
      node_of[a] = x;
    }
  }
  throw_if_stopped("the cut");
  const size_t m = options.min_cluster_rows > 0
                       ? std::max<size_t>(2, static_cast<size_t>(options.min_cluster_rows))
                       : std::max<size_t>(2, static_cast<size_t>(std::ceil(options.min_cluster_size * n)));
  out.min_size = m;

  // Condensed tree: clusters born at a dendrogram node; a leaf cluster has no child clusters.
  // Stability (excess of mass, lambda = 1 / distance): every row leaving cluster c at distance
  // h (falling out in a small side, or all rows when c splits or ends) adds 1/h - 1/birth(c).
  struct Cluster {
    uint32_t node;
    double birth;
    size_t parent;
    bool split = false;
    double stability = 0.0;
  };
  double tiny = std::numeric_limits<double>::infinity();  // lambda cap for zero-length edges
  for (const auto& x : e)
    if (x.weight > 0) tiny = std::min(tiny, x.weight);
  tiny = std::isfinite(tiny) ? tiny * 0.5 : 1.0;
  auto lambda = [&](double h) { return std::isinf(h) ? 0.0 : 1.0 / std::max(h, tiny); };
  std::vector<Cluster> clusters{{static_cast<uint32_t>(nodes - 1), std::numeric_limits<double>::infinity(), kNone}};
  std::vector<std::pair<uint32_t, size_t>> stack{{static_cast<uint32_t>(nodes - 1), 0}};
  while (!stack.empty()) {
    const auto [x, c] = stack.back();
    stack.pop_back();
    if (x < n) continue;
    const uint32_t a = left[x], b = right[x];
    const bool big_a = size[a] >= m, big_b = size[b] >= m;
    const double gain = lambda(height[x]) - lambda(clusters[c].birth);
    if (big_a && big_b) {
      clusters[c].split = true;
      clusters[c].stability += double(size[x]) * gain;
      clusters.push_back({a, height[x], c});
      stack.push_back({a, clusters.size() - 1});
      clusters.push_back({b, height[x], c});
      stack.push_back({b, clusters.size() - 1});
    } else if (big_a) {
      clusters[c].stability += double(size[b]) * gain;
      stack.push_back({a, c});
    } else if (big_b) {
      clusters[c].stability += double(size[a]) * gain;
      stack.push_back({b, c});
    } else {
      clusters[c].stability += double(size[x]) * gain;
    }
  }
  throw_if_stopped("the cut");
  // Which clusters become percepts: the leaves, or the excess-of-mass choice (bottom-up, a
  // cluster is kept instead of its descendants when its stability is at least theirs; the root
  // and clusters above max_cluster_size are never kept).
  std::vector<char> chosen(clusters.size(), 0);
  if (options.select == "leaf") {
    for (size_t c = 0; c < clusters.size(); ++c) chosen[c] = !clusters[c].split;
    if (options.epsilon > 0.0) {
      // A leaf born below epsilon is replaced by its nearest ancestor born at or above it (or
      // by the root's child it descends from: never the root). Clusters are stored parents
      // first, so one top-down pass marks every chosen cluster's descendants as covered.
      std::vector<char> lift(clusters.size(), 0);
      for (size_t c = 1; c < clusters.size(); ++c) {
        if (!chosen[c] || clusters[c].birth >= options.epsilon) continue;
        size_t a = c;
        while (clusters[a].parent != 0 && clusters[a].birth < options.epsilon) a = clusters[a].parent;
        if (a != c) {
          chosen[c] = 0;
          lift[a] = 1;
        }
      }
      std::vector<char> covered(clusters.size(), 0);
      for (size_t c = 1; c < clusters.size(); ++c) {
        const size_t p = clusters[c].parent;
        covered[c] = p != kNone && p != 0 && (covered[p] || lift[p]);
        if (lift[c]) chosen[c] = !covered[c];
        if (covered[c]) chosen[c] = 0;
      }
    }
  } else {
    const size_t cap = static_cast<size_t>(std::floor(options.max_cluster_size * n));
    std::vector<double> best(clusters.size(), 0.0), below(clusters.size(), 0.0);
    std::vector<char> keep(clusters.size(), 0);
    for (size_t c = clusters.size(); c-- > 0;) {
      const bool can = c != 0 && size[clusters[c].node] <= cap;
      if (!clusters[c].split) {
        keep[c] = can || c == 0;
        best[c] = can ? clusters[c].stability : 0.0;
      } else if (can && clusters[c].stability >= below[c]) {
        keep[c] = 1;
        best[c] = clusters[c].stability;
      } else {
        best[c] = below[c];
      }
      if (clusters[c].parent != kNone) below[clusters[c].parent] += best[c];
    }
    // Top-down: a kept cluster with no kept ancestor is chosen.
    std::vector<char> covered(clusters.size(), 0);
    for (size_t c = 0; c < clusters.size(); ++c) {
      const bool up = clusters[c].parent != kNone && (covered[clusters[c].parent] || chosen[clusters[c].parent]);
      covered[c] = up;
      chosen[c] = !up && keep[c];
    }
  }
  std::vector<std::vector<uint32_t>> groups;
  std::vector<double> scale, birth;
  for (size_t ci = 0; ci < clusters.size(); ++ci) {
    if (!chosen[ci]) continue;
    const Cluster& c = clusters[ci];
    std::vector<uint32_t> rows, todo{c.node};
    while (!todo.empty()) {
      const uint32_t x = todo.back();
      todo.pop_back();
      if (x < n) rows.push_back(x);
      else {
        todo.push_back(left[x]);
        todo.push_back(right[x]);
      }
    }
    groups.push_back(std::move(rows));
    scale.push_back(height[c.node]);
    birth.push_back(c.birth);
  }
  assign_labels(std::move(groups), std::move(scale), std::move(birth), out);
  return out;
}

namespace {

// Runs work on min(threads, items / 64) threads (at least one, this one among them).
template <class F>
void run_threads(F& work, int threads, size_t items) {
  const int T = std::max(1, std::min<int>(threads, static_cast<int>(items / 64)));
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(std::ref(work));
  work();
  for (auto& th : pool) th.join();
}

struct NearCore {
  double distance = std::numeric_limits<double>::infinity();
  int label = 0;  // 0: no core row within the search's reach
};

// Per outside row, its nearest core row within max_dist (exact: every core row, bound-filtered;
// ties to the first core row).
std::vector<NearCore> nearest_core_exact(const features::FeatureSet& set, const std::vector<int>& labels,
                                         const std::vector<uint32_t>& core_rows, const std::vector<uint32_t>& outside,
                                         double max_dist, int threads) {
  const BoundSummaries s = summarise(set, 32, 16);
  Columns cols;
  cols.fill(s, core_rows, nullptr);
  const int G = s.hist_groups, Gt = s.texture_groups;
  const float inv_pixels = 1.0f / static_cast<float>(set.window_pixels);
  std::vector<NearCore> out(outside.size());
  std::atomic<size_t> next{0};
  auto work = [&]() {
    ExactDistance ex(set, s.sq_norm);
    float lb[kLanes], tlb[kLanes];
    for (;;) {
      const size_t i = next.fetch_add(1);
      if (i >= outside.size() || (i % 1024 == 0 && util::stop_requested())) break;  // join_cores throws
      const size_t p = outside[i];
      ex.load(p);
      double best = max_dist;
      size_t best_lane = kNone;
      for (size_t base = 0; base < core_rows.size(); base += kLanes) {
        lane_bounds(cols.block(base), &s.hist_norm[p * G], &s.texture_sum[p * Gt], G, Gt, inv_pixels, lb, tlb);
        const float thr = float_above(best);
        for (int l = 0; l < kLanes; ++l) {
          const size_t lane = base + l;
          if (!(lb[l] < thr) || lane >= core_rows.size()) continue;
          const double h = ex.hist(core_rows[lane]);
          if (h + tlb[l] > best) continue;
          const double d = h + ex.texture(core_rows[lane]);
          if (d < best || (d == best && best_lane == kNone)) {
            best = d;
            best_lane = lane;
          }
        }
      }
      if (best_lane != kNone) out[i] = {best, labels[core_rows[best_lane]]};
    }
  };
  run_threads(work, threads, outside.size());
  return out;
}

// The same through a search tree over the core rows (index/search_tree.hpp): join_checks
// leaves a query, every reached leaf searched, so the distance is exact to the nearest core row
// of those leaves (approximate overall; exact when join_checks reaches every leaf).
std::vector<NearCore> nearest_core_by_tree(const features::FeatureSet& set, const std::vector<int>& labels,
                                           const std::vector<uint32_t>& core_rows, const std::vector<uint32_t>& outside,
                                           const ClusterOptions& options) {
  std::vector<size_t> rows(core_rows.begin(), core_rows.end());
  std::vector<int> core_labels(rows.size());
  for (size_t k = 0; k < rows.size(); ++k) core_labels[k] = labels[rows[k]];
  index::SearchTreeOptions to;
  to.checks = options.join_checks;
  const index::SearchTree tree(std::make_shared<features::FeatureSet>(set.subset(rows)), core_labels, to);
  std::vector<NearCore> out(outside.size());
  std::atomic<size_t> next{0};
  auto work = [&]() {
    for (;;) {
      const size_t i = next.fetch_add(1);
      if (i >= outside.size() || (i % 1024 == 0 && util::stop_requested())) break;  // join_cores throws
      const index::Neighbour nb = tree.search(set, outside[i], options.join_checks, 0.0);
      if (nb.index >= 0) out[i] = {nb.distance, core_labels[static_cast<size_t>(nb.index)]};
    }
  };
  run_threads(work, options.threads, outside.size());
  return out;
}

}  // namespace

void join_cores(const features::FeatureSet& set, Clustering& cl, const ClusterOptions& options) {
  options.Check();
  const size_t n = set.rows();
  util::require(cl.labels.size() == n, "join_cores", "labels do not match the feature rows");
  if (cl.clusters == 0) return;
  std::vector<uint32_t> core_rows, outside;
  for (uint32_t r = 0; r < n; ++r) (cl.labels[r] > 0 ? core_rows : outside).push_back(r);
  if (outside.empty()) return;
  const bool gate = options.join == "gate";
  std::vector<double> limit(cl.clusters);
  double max_limit = 0.0;
  for (int k = 0; k < cl.clusters; ++k) {
    limit[k] = gate ? std::numeric_limits<double>::infinity() : options.join_factor * cl.core_scale[k];
    max_limit = std::max(max_limit, limit[k]);
  }
  const bool tree = options.join_search == "tree" ||
                    (options.join_search == "auto" && double(outside.size()) * double(core_rows.size()) > kJoinExactPairs);
  const auto near = tree ? nearest_core_by_tree(set, cl.labels, core_rows, outside, options)
                         : nearest_core_exact(set, cl.labels, core_rows, outside, max_limit, options.threads);
  throw_if_stopped("the join");
  std::vector<int> joined(outside.size(), 0);
  for (size_t i = 0; i < outside.size(); ++i)
    if (near[i].label > 0 && near[i].distance <= limit[near[i].label - 1]) joined[i] = near[i].label;
  if (gate) {
    // Leave the `unassigned` share of all rows farthest from the cores (whole ties: a row is
    // refused only with every row at its distance, so the gate is a distance, not a count).
    const size_t refuse = std::min(outside.size(), static_cast<size_t>(std::floor(options.unassigned * double(n))));
    cl.gate = std::numeric_limits<double>::infinity();
    if (refuse > 0) {
      std::vector<double> d(outside.size());  // infinity where no core row was within reach
      for (size_t i = 0; i < outside.size(); ++i) d[i] = near[i].distance;
      std::nth_element(d.begin(), d.end() - static_cast<std::ptrdiff_t>(refuse), d.end());
      const double first_refused = *(d.end() - static_cast<std::ptrdiff_t>(refuse));
      double bound = -1.0;  // the largest distance below first_refused
      for (const NearCore& x : near)
        if (x.distance < first_refused) bound = std::max(bound, x.distance);
      cl.gate = std::max(bound, 0.0);
      for (size_t i = 0; i < outside.size(); ++i)
        if (!(near[i].distance <= cl.gate)) joined[i] = 0;
    }
  }
  for (size_t i = 0; i < outside.size(); ++i)
    if (joined[i] > 0) {
      cl.labels[outside[i]] = joined[i];
      ++cl.joined;
    }
}

Clustering cluster_percepts(const features::FeatureSet& set, const Mst& tree, const ClusterOptions& options) {
  Clustering cl = cut_tree(set.rows(), tree.edges, options);
  if (options.rule == "condensed" && options.join != "none") join_cores(set, cl, options);
  return cl;
}

double adjusted_rand_index(const std::vector<int>& a, const std::vector<int>& b) {
  util::require(a.size() == b.size(), "adjusted_rand_index", "the labellings have different lengths");
  auto pairs = [](double c) { return c * (c - 1.0) / 2.0; };
  // Pair counts of the contingency table, the rows and the columns (labels as dense indices).
  auto dense = [](const std::vector<int>& x) {
    std::vector<int> sorted(x);
    std::sort(sorted.begin(), sorted.end());
    sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
    std::vector<size_t> out(x.size());
    for (size_t i = 0; i < x.size(); ++i)
      out[i] = static_cast<size_t>(std::lower_bound(sorted.begin(), sorted.end(), x[i]) - sorted.begin());
    return std::make_pair(out, sorted.size());
  };
  const auto [da, na] = dense(a);
  const auto [db, nb] = dense(b);
  std::vector<uint64_t> cells(a.size());
  for (size_t i = 0; i < a.size(); ++i) cells[i] = static_cast<uint64_t>(da[i]) * nb + db[i];
  std::sort(cells.begin(), cells.end());
  double index = 0.0;
  for (size_t i = 0, j = 0; i < cells.size(); i = j) {
    while (j < cells.size() && cells[j] == cells[i]) ++j;
    index += pairs(double(j - i));
  }
  std::vector<double> ca(na, 0.0), cb(nb, 0.0);
  for (size_t i = 0; i < a.size(); ++i) ca[da[i]] += 1.0, cb[db[i]] += 1.0;
  double sa = 0.0, sb = 0.0;
  for (double c : ca) sa += pairs(c);
  for (double c : cb) sb += pairs(c);
  const double all = pairs(double(a.size()));
  const double expected = all > 0.0 ? sa * sb / all : 0.0, top = 0.5 * (sa + sb);
  if (top == expected) return 1.0;
  return (index - expected) / (top - expected);
}

}  // namespace wmscene::percepts
