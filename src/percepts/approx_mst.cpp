#include "percepts/approx_mst.hpp"

#include <algorithm>
#include <atomic>
#include <functional>
#include <memory>
#include <numeric>
#include <queue>
#include <thread>

#include "index/search_tree.hpp"
#include "percepts/bounds.hpp"
#include "percepts/parallel_rows.hpp"
#include "percepts/union_find.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::percepts {

void ApproxMstOptions::Check() const {
  util::require(k >= 1 && k <= 1000, "ApproxMstOptions.k", "must be in 1..1000");
  util::require(checks >= 1, "ApproxMstOptions.checks", "must be at least 1");
  util::require(branching >= 2 && branching <= 64, "ApproxMstOptions.branching", "must be in 2..64");
  util::require(leaf_size >= 1, "ApproxMstOptions.leaf_size", "must be at least 1");
  util::require(window >= 0 && grid_cols >= 0, "ApproxMstOptions.window", "window and grid_cols must not be negative");
  util::require(rounds >= 0 && rounds <= 100, "ApproxMstOptions.rounds", "must be in 0..100");
  util::require(random >= 0 && random <= 1000, "ApproxMstOptions.random", "must be in 0..1000");
  util::require(min_change >= 0.0 && min_change < 1.0, "ApproxMstOptions.min_change", "must be a share in [0, 1)");
  if (share) share->Check();
}

void KnnShare::Check() const {
  util::require(parts >= 1 && part >= 0 && part < parts, "KnnShare.part", "needs 0 <= part < parts");
  util::require(parts == 1 || exchange, "KnnShare.exchange", "is required with more than one part");
}

std::pair<size_t, size_t> share_rows(size_t n, int part, int parts) {
  util::require(parts >= 1 && part >= 0 && part < parts, "share_rows", "needs 0 <= part < parts");
  const auto at = [&](int p) { return static_cast<size_t>((static_cast<unsigned __int128>(n) * p) / parts); };
  return {at(part), at(part + 1)};
}

void check_mst_method(const std::string& method, const std::string& where) {
  util::require(method == "exact" || method == "approx" || method == "auto", where,
                "must be exact, approx or auto, not '" + method + "'");
}

bool approx_chosen(const std::string& method, size_t rows) {
  check_mst_method(method, "mst method");
  return method == "approx" || (method == "auto" && rows > kAutoExactRows);
}

Mst spanning_tree(const features::FeatureSet& set, const std::string& method, const MstOptions& options,
                  const ApproxMstOptions& approx) {
  return approx_chosen(method, set.rows()) ? approximate_spanning_tree(set, options, approx)
                                           : minimum_spanning_tree(set, options);
}

namespace {

using namespace detail;

// The k nearest rows found so far for one query, ascending by (distance, row), no row twice.
class Nearest {
 public:
  explicit Nearest(int k) : k_(k), d_(k), r_(k) {}
  void clear() { size_ = 0; }
  int size() const { return size_; }
  double kth() const { return size_ < k_ ? kInf : d_[k_ - 1]; }
  // The float threshold of the bound filter: a lane passes when its bound is below it. A k-th
  // distance of 0 cannot be beaten (-inf stops the filter).
  float threshold() const {
    if (size_ < k_) return kInfF;
    return d_[k_ - 1] <= 0.0 ? -kInfF : float_above(d_[k_ - 1]);
  }
  void offer(double d, uint32_t row) {
    if (size_ == k_ && !before(d, row, k_ - 1)) return;
    for (int i = 0; i < size_; ++i)
      if (r_[i] == row) return;  // a tree centre is also a leaf member
    int i = size_ < k_ ? size_++ : k_ - 1;
    for (; i > 0 && before(d, row, i - 1); --i) d_[i] = d_[i - 1], r_[i] = r_[i - 1];
    d_[i] = d, r_[i] = row;
  }
  double distance(int i) const { return d_[i]; }
  uint32_t row(int i) const { return r_[i]; }

 private:
  bool before(double d, uint32_t row, int i) const { return d < d_[i] || (d == d_[i] && row < r_[i]); }
  int k_, size_ = 0;
  std::vector<double> d_;
  std::vector<uint32_t> r_;
};

// The kNN lists of every row, row-major n x k, ascending by (distance, row); kNone where fewer
// were found. fresh: the entry came in during the last round (NN-descent's "new" flag).
struct KnnLists {
  int k = 0;
  std::vector<uint32_t> nbr;
  std::vector<double> dist;
  std::vector<uint8_t> fresh;
  KnnLists(size_t n, int k_) : k(k_), nbr(n * k_, kNone), dist(n * k_, kInf), fresh(n * k_, 0) {}
  void store(size_t q, const Nearest& near, const KnnLists* before) {
    for (int i = 0; i < k; ++i) {
      const size_t at = q * k + i;
      nbr[at] = i < near.size() ? near.row(i) : kNone;
      dist[at] = i < near.size() ? near.distance(i) : kInf;
      bool old = false;
      if (before)
        for (int j = 0; j < k && !old; ++j) old = before->nbr[q * k + j] == nbr[at];
      fresh[at] = nbr[at] != kNone && !old;
    }
  }
};

// The kNN rounds' row-parallel scans (parallel_rows.hpp), with the stop message of this stage.
template <class Make>
uint64_t parallel_rows(size_t begin, size_t end, int threads, Make make) {
  return detail::parallel_rows(begin, end, threads, make, "approximate MST", "no tree was built");
}

// First lists from the search tree: each row's own leaf, then best-bin-first (as
// SearchTree::search with checks > 1: descend to the nearest centre, keep the other children by
// their centre's distance, restart from the nearest kept) over checks - 1 more leaves; a
// centre is a row too, its exact distance is offered. Members of a leaf pass the lower-bound
// filter before an exact distance. Returns the exact distances computed.
uint64_t knn_from_tree(const features::FeatureSet& set, const index::TreeArrays& t, const BoundSummaries& s, int checks,
                       int window, long grid_cols, int threads, std::pair<size_t, size_t> rows, KnnLists& out) {
  const size_t n = set.rows();
  // Bound columns in leaf order: a leaf's members are consecutive lanes.
  std::vector<uint32_t> order(t.members.begin(), t.members.end());
  Columns cols;
  cols.fill(s, order, nullptr);
  std::vector<uint32_t> leaf_of(n, 0);
  for (size_t node = 0; node < t.child_count.size(); ++node)
    if (t.child_count[node] == 0)
      for (int64_t m = t.member_begin[node]; m < t.member_begin[node] + t.member_count[node]; ++m)
        leaf_of[t.members[m]] = static_cast<uint32_t>(node);
  const int G = s.hist_groups, Gt = s.texture_groups;
  const float inv_pixels = 1.0f / static_cast<float>(set.window_pixels);
  // Row offsets of the neighbouring windows: along the row, and the three above and below.
  std::vector<long> offsets;
  for (long d = 1; d <= window; ++d) offsets.insert(offsets.end(), {-d, d});
  if (grid_cols > 0)
    for (long d = -1; d <= 1; ++d) offsets.insert(offsets.end(), {-grid_cols + d, grid_cols + d});
  return parallel_rows(rows.first, rows.second, threads, [&] {
    return [&, ex = ExactDistance(set, s.sq_norm), near = Nearest(out.k)](size_t first, size_t last) mutable {
    uint64_t cnt = 0;
    float lb[kLanes], tlb[kLanes];
    double ds[64];
    for (size_t q = first; q < last; ++q) {
      ex.load(q);
      near.clear();
      const float* uh = &s.hist_norm[q * G];
      const float* ut = &s.texture_sum[q * Gt];
      auto scan_leaf = [&](size_t node) {
        const size_t b = static_cast<size_t>(t.member_begin[node]), e = b + static_cast<size_t>(t.member_count[node]);
        for (size_t base = b / kLanes * kLanes; base < e; base += kLanes) {
          if (near.threshold() == -kInfF) return;
          lane_bounds(cols.block(base), uh, ut, G, Gt, inv_pixels, lb, tlb);
          for (int l = 0; l < kLanes; ++l) {
            const size_t p = base + l;
            if (p < b || p >= e || !(lb[l] < near.threshold())) continue;
            const uint32_t r = order[p];
            if (r == q) continue;
            const double h = ex.hist(r);
            ++cnt;
            if (h + tlb[l] > near.kth()) continue;
            near.offer(h + ex.texture(r), r);
          }
        }
      };
      // The neighbouring rows first (neighbouring windows of a frame, as core_distances seeds).
      for (const long off : offsets) {
        const long r = static_cast<long>(q) + off;
        if (r < 0 || r >= static_cast<long>(n) || !(pair_bound(s, q, r, inv_pixels) < near.threshold())) continue;
        ++cnt;
        near.offer(ex.distance(r), static_cast<uint32_t>(r));
      }
      const size_t own = leaf_of[q];
      scan_leaf(own);
      using Branch = std::pair<double, size_t>;
      std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>> heap;
      if (checks > 1) heap.push({0.0, 0});
      for (int leaves = 1; !heap.empty() && leaves < checks;) {
        size_t node = heap.top().second;
        heap.pop();
        while (t.child_count[node] > 0) {
          const size_t b = static_cast<size_t>(t.child_begin[node]);
          size_t best = b;
          for (int32_t c = 0; c < t.child_count[node]; ++c) {
            const uint32_t r = static_cast<uint32_t>(t.centre[b + c]);
            ds[c] = ex.distance(r);
            ++cnt;
            if (r != q) near.offer(ds[c], r);
            if (ds[c] < ds[best - b]) best = b + c;
          }
          for (int32_t c = 0; c < t.child_count[node]; ++c)
            if (b + c != best) heap.push({ds[c], b + c});
          node = best;
        }
        if (node == own) continue;
        scan_leaf(node);
        ++leaves;
      }
      out.store(q, near, nullptr);
    }
    return cnt;
    };
  });
}

// splitmix64's finaliser: a well-spread 64-bit hash.
uint64_t mix(uint64_t x) {
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// One round of NN-descent (Dong, Charikar & Li 2011) in its "pull" form: each row offers itself
// the neighbours of its neighbours and of the rows that list it (reverse lists, at most k a row),
// for the pairs where one of the two links is fresh (the others were tried in an earlier
// round). Reads the lists of the last round and writes new ones for rows.first .. rows.second - 1,
// so the rounds do not depend on the order of the rows, the threads or the parts. Returns the
// exact distances computed; *changed gets the entries that came in.
uint64_t descent_round(const features::FeatureSet& set, const BoundSummaries& s, int threads, int random,
                       uint64_t seed, std::pair<size_t, size_t> rows, const KnnLists& in, KnnLists& out,
                       uint64_t* changed) {
  const size_t n = set.rows();
  const int k = in.k;
  // Reverse lists: the first k rows (in row order) that list each row.
  std::vector<uint32_t> rev(n * k, kNone);
  std::vector<uint8_t> rev_fresh(n * k, 0);
  std::vector<int> rev_size(n, 0);
  for (size_t q = 0; q < n; ++q)
    for (int i = 0; i < k; ++i) {
      const uint32_t j = in.nbr[q * k + i];
      if (j == kNone || rev_size[j] == k) continue;
      rev[static_cast<size_t>(j) * k + rev_size[j]] = static_cast<uint32_t>(q);
      rev_fresh[static_cast<size_t>(j) * k + rev_size[j]++] = in.fresh[q * k + i];
    }
  const float inv_pixels = 1.0f / static_cast<float>(set.window_pixels);
  std::atomic<uint64_t> came_in{0};
  const uint64_t exact = parallel_rows(rows.first, rows.second, threads, [&] {
    // seen[r] == q: r was offered to q already.
    return [&, ex = ExactDistance(set, s.sq_norm), near = Nearest(k), seen = std::vector<uint32_t>(n, kNone)](
               size_t first, size_t last) mutable {
    uint64_t cnt = 0, in_count = 0;
    for (size_t q = first; q < last; ++q) {
      ex.load(q);
      near.clear();
      seen[q] = static_cast<uint32_t>(q);
      for (int i = 0; i < k && in.nbr[q * k + i] != kNone; ++i) {
        near.offer(in.dist[q * k + i], in.nbr[q * k + i]);
        seen[in.nbr[q * k + i]] = static_cast<uint32_t>(q);
      }
      auto consider = [&](uint32_t r) {
        if (seen[r] == q) return;
        seen[r] = static_cast<uint32_t>(q);
        if (!(pair_bound(s, q, r, inv_pixels) < near.threshold())) return;
        ++cnt;
        near.offer(ex.distance(r), r);
      };
      // Through j (a neighbour of q, or a row listing q): j's neighbours where a link is fresh.
      auto through = [&](uint32_t j, bool link_fresh) {
        for (int i = 0; i < k && in.nbr[static_cast<size_t>(j) * k + i] != kNone; ++i)
          if (link_fresh || in.fresh[static_cast<size_t>(j) * k + i]) consider(in.nbr[static_cast<size_t>(j) * k + i]);
      };
      for (int i = 0; i < k && in.nbr[q * k + i] != kNone; ++i) through(in.nbr[q * k + i], in.fresh[q * k + i]);
      for (int i = 0; i < rev_size[q]; ++i) {
        const uint32_t j = rev[q * k + i];
        if (rev_fresh[q * k + i]) consider(j);
        through(j, rev_fresh[q * k + i]);
      }
      // A few rows drawn at random (a hash of seed, round and row): a set of rows whose lists
      // hold only each other (a mixed leaf's stragglers) is left this way.
      for (int i = 0; i < random; ++i)
        consider(static_cast<uint32_t>(mix(seed + q * 0x9e3779b97f4a7c15ull + static_cast<uint64_t>(i)) % n));
      out.store(q, near, &in);
      for (int i = 0; i < k; ++i) in_count += out.fresh[q * k + i];
    }
    came_in += in_count;
    return cnt;
    };
  });
  *changed = came_in.load();
  return exact;
}

}  // namespace

Mst approximate_spanning_tree(const features::FeatureSet& set, const MstOptions& options,
                              const ApproxMstOptions& approx) {
  options.Check();
  approx.Check();
  util::require(options.core_k == 0, "MstOptions.core_k",
                "the approximate MST needs the plain distance (core k 0): mutual reachability needs exact core distances");
  util::require(options.forced == nullptr, "MstOptions.forced", "is set by the approximate MST itself");
  set.Check("approximate_spanning_tree");
  const size_t n = set.rows();
  util::require(n < kNone, "approximate_spanning_tree", "too many rows");
  if (n <= 1) {
    if (approx.share && approx.share->release) approx.share->release();
    return minimum_spanning_tree(set, options);
  }
  util::Stopwatch clock;
  const int k = static_cast<int>(std::min<size_t>(static_cast<size_t>(approx.k), n - 1));

  // 1. The search tree (distinct labels: no node is pure, only its arrays are used) and the graph.
  index::TreeArrays tree;
  {
    index::SearchTreeOptions to;
    to.branching = approx.branching;
    to.leaf_size = approx.leaf_size;
    to.seed = approx.seed;
    std::vector<int> labels(n);
    std::iota(labels.begin(), labels.end(), 0);
    const std::shared_ptr<const features::FeatureSet> view(&set, [](const features::FeatureSet*) {});
    tree = index::SearchTree(view, std::move(labels), to).arrays();
  }
  const BoundSummaries s = summarise(set, options.hist_groups, options.texture_groups);
  // This process's rows (all of them without a share); exchange() completes the lists and sums
  // the counts over the parts.
  const KnnShare* share = approx.share && approx.share->parts > 1 ? approx.share : nullptr;
  const auto rows = share ? share_rows(n, share->part, share->parts) : std::make_pair(size_t{0}, n);
  auto exchange = [&](KnnLists& l, std::array<uint64_t, 2>& sums) {
    if (share) share->exchange(l.nbr, l.dist, l.fresh, k, sums);
  };
  KnnLists lists(n, k);
  std::array<uint64_t, 2> sums{
      knn_from_tree(set, tree, s, approx.checks, approx.window, approx.grid_cols, options.threads, rows, lists), 0};
  exchange(lists, sums);
  uint64_t knn_exact = sums[0];
  tree = {};
  for (int round = 0; round < approx.rounds; ++round) {
    KnnLists next(n, k);
    uint64_t changed = 0;
    sums = {descent_round(set, s, options.threads, approx.random, mix(approx.seed + 1000003ull * (round + 1)), rows,
                          lists, next, &changed),
            0};
    sums[1] = changed;
    exchange(next, sums);
    knn_exact += sums[0];
    lists = std::move(next);
    if (static_cast<double>(sums[1]) <= approx.min_change * static_cast<double>(n) * k) break;
  }
  if (approx.share && approx.share->release) approx.share->release();
  if (share && share->part > 0) {  // a helper: its share of the graph is done
    Mst helper;
    helper.stats.knn_exact = knn_exact;
    helper.stats.knn_seconds = clock.seconds();
    return helper;
  }
  const std::vector<uint32_t>& nbr = lists.nbr;
  const std::vector<double>& dist = lists.dist;

  // 2. Kruskal on the graph's edges in the cut's deterministic order (a pair that both rows list
  // comes twice; the second joins nothing).
  std::vector<MstEdge> edges;
  edges.reserve(n * k);
  for (size_t q = 0; q < n; ++q)
    for (int i = 0; i < k && nbr[q * k + i] != kNone; ++i) {
      const uint32_t a = static_cast<uint32_t>(q), b = nbr[q * k + i];
      edges.push_back({std::min(a, b), std::max(a, b), dist[q * k + i]});
    }
  std::sort(edges.begin(), edges.end(), edge_before);
  UnionFind uf(n);
  std::vector<MstEdge> forest;
  for (const auto& e : edges) {
    const uint32_t a = uf.find(e.u), b = uf.find(e.v);
    if (a == b) continue;
    uf.parent[b] = a;
    forest.push_back(e);
  }
  edges = {};
  const double knn_seconds = clock.seconds();

  // 3. The pieces joined by their exact nearest pairs: Prim around the forest.
  MstOptions mo = options;
  mo.forced = &forest;
  Mst out = minimum_spanning_tree(set, mo);
  out.stats.knn_exact = knn_exact;
  out.stats.knn_pieces = n - forest.size();
  out.stats.knn_seconds = knn_seconds;
  return out;
}

}  // namespace wmscene::percepts
