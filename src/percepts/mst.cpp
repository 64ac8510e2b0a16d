#include "percepts/mst.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <queue>
#include <thread>

#include "percepts/bounds.hpp"
#include "percepts/spin_barrier.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::percepts {

void MstOptions::Check() const {
  util::require(threads >= 1 && threads <= 256, "MstOptions.threads", "must be in 1..256");
  util::require(core_k >= 0, "MstOptions.core_k", "must not be negative");
  util::require(hist_groups >= 1 && hist_groups <= 1024, "MstOptions.hist_groups", "must be in 1..1024");
  util::require(texture_groups >= 1 && texture_groups <= 1024, "MstOptions.texture_groups", "must be in 1..1024");
  util::require(!forced || core_k == 0, "MstOptions.forced", "needs the plain distance (core_k 0)");
}

std::vector<MstEdge> restricted_forest(const std::vector<MstEdge>& tree, const std::vector<uint32_t>& keep) {
  std::vector<MstEdge> out;
  for (const auto& e : tree) {
    util::require(e.u < keep.size() && e.v < keep.size(), "restricted_forest", "an edge names a row outside keep");
    if (keep[e.u] != kDropped && keep[e.v] != kDropped) out.push_back({keep[e.u], keep[e.v], e.weight});
  }
  return out;
}

namespace {

using namespace detail;

// One thread's share of the vertices outside the tree (swap-removal keeps them dense).
struct Partition {
  HalfColumns c;
  std::vector<float> bestf;   // best distance rounded up to float (-inf for empty lanes)
  std::vector<double> bestd;  // best distance to the tree
  std::vector<uint32_t> id;   // row of each lane
  size_t m = 0;               // live lanes

  void remove_lane(size_t lane, std::vector<uint32_t>& pos) {
    const size_t last = m - 1;
    if (lane != last) {
      c.move_lane(lane, last);
      bestf[lane] = bestf[last];
      bestd[lane] = bestd[last];
      id[lane] = id[last];
      pos[id[lane]] = static_cast<uint32_t>(lane);
    }
    bestf[last] = -kInfF;
    bestd[last] = kInf;
    m = last;
  }
};

struct Candidate {
  double value = kInf;
  uint32_t row = kNone;
  bool better_than(const Candidate& o) const {
    return value < o.value || (value == o.value && row < o.row);
  }
};

struct Counters {
  uint64_t pairs = 0, hist = 0, full = 0;
};

}  // namespace

std::vector<double> core_distances(const features::FeatureSet& set, int k, const MstOptions& options,
                                   MstStats* stats) {
  options.Check();
  set.Check("core_distances");
  util::require(k >= 1, "core_k", "must be at least 1");
  const size_t n = set.rows();
  util::require(n > static_cast<size_t>(k), "core_k", "needs more rows than k (" + std::to_string(n) + " rows)");
  const BoundSummaries s = summarise(set, options.hist_groups, options.texture_groups);
  std::vector<uint32_t> all(n);
  for (size_t i = 0; i < n; ++i) all[i] = static_cast<uint32_t>(i);
  Columns cols;
  cols.fill(s, all, nullptr);
  const int G = s.hist_groups, Gt = s.texture_groups;
  const float inv_pixels = 1.0f / static_cast<float>(set.window_pixels);
  std::vector<double> core(n, 0.0);
  const int T = std::min<int>(options.threads, static_cast<int>(n));
  std::vector<Counters> counters(T);
  std::atomic<size_t> next{0};
  // Rows are processed kTile at a time: each block of bounds is read once for the whole tile
  // (the scan is bound by memory otherwise).
  constexpr size_t kTile = 8;
  auto work = [&](int t) {
    std::vector<ExactDistance> ex;
    for (size_t i = 0; i < kTile; ++i) ex.emplace_back(set, s.sq_norm);
    std::vector<std::priority_queue<double>> heap(kTile);  // the k smallest distances so far (max on top)
    float lb[kLanes], tlb[kLanes];
    Counters cnt;
    for (;;) {
      const size_t a = next.fetch_add(64);
      if (a >= n || util::stop_requested()) break;
      for (size_t row0 = a; row0 < std::min(n, a + 64); row0 += kTile) {
        const size_t tile = std::min(kTile, n - row0);
        size_t lo[kTile], hi[kTile];
        float thr[kTile];
        for (size_t i = 0; i < tile; ++i) {
          const size_t row = row0 + i;
          ex[i].load(row);
          heap[i] = {};
          // Seed with the neighbouring rows (neighbouring windows of a frame), then filter.
          lo[i] = row >= static_cast<size_t>(k) ? row - k : 0;
          hi[i] = std::min(n, row + k + 1);
        }
        auto offer = [&](size_t i, size_t b) {
          const double d = ex[i].distance(b);
          ++cnt.full;
          auto& h = heap[i];
          if (h.size() < static_cast<size_t>(k)) h.push(d);
          else if (d < h.top()) {
            h.pop();
            h.push(d);
          }
          // A k-th distance of 0 cannot improve: -inf stops the filter for this row.
          if (h.size() == static_cast<size_t>(k)) thr[i] = h.top() <= 0.0 ? -kInfF : float_above(h.top());
        };
        for (size_t i = 0; i < tile; ++i) {
          thr[i] = kInfF;
          for (size_t b = lo[i]; b < hi[i]; ++b)
            if (b != row0 + i) offer(i, b);
        }
        for (size_t base = 0; base < n; base += kLanes) {
          const float* blk = cols.block(base);
          for (size_t i = 0; i < tile; ++i) {
            const size_t row = row0 + i;
            if (thr[i] == -kInfF) continue;
            lane_bounds(blk, &s.hist_norm[row * G], &s.texture_sum[row * Gt], G, Gt, inv_pixels, lb, tlb);
            uint32_t bits = 0;
            for (int l = 0; l < kLanes; ++l) bits |= static_cast<uint32_t>(lb[l] < thr[i]) << l;
            for (; bits != 0; bits &= bits - 1) {
              const size_t b = base + __builtin_ctz(bits);
              if (b < n && b != row && (b < lo[i] || b >= hi[i])) offer(i, b);
            }
          }
        }
        cnt.pairs += tile * round_up(n);
        for (size_t i = 0; i < tile; ++i) core[row0 + i] = heap[i].top();
      }
    }
    counters[t] = cnt;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (util::stop_requested())
    throw util::Interrupted("core distances: stopped by a signal; no tree was made", util::stop_signal());
  if (stats)
    for (const auto& c : counters) {
      stats->core_pairs += c.pairs;
      stats->core_exact += c.full;
    }
  return core;
}

Mst minimum_spanning_tree(const features::FeatureSet& set, const MstOptions& options) {
  options.Check();
  set.Check("minimum_spanning_tree");
  const size_t n = set.rows();
  util::require(n < kNone, "minimum_spanning_tree", "too many rows");
  Mst out;
  if (options.core_k > 0) {
    util::Stopwatch clock;
    out.core_distance = core_distances(set, options.core_k, options, &out.stats);
    out.stats.core_seconds = clock.seconds();
  }
  if (n <= 1) return out;
  util::Stopwatch clock;
  const bool mr = options.core_k > 0;
  const BoundSummaries s = summarise(set, options.hist_groups, options.texture_groups);
  const int G = s.hist_groups, Gt = s.texture_groups;
  const float inv_pixels = 1.0f / static_cast<float>(set.window_pixels);
  const int T = std::max(1, std::min<int>(options.threads, static_cast<int>(n / 64)));

  // Forced edges (options.forced): adjacency lists, and the tree starts in the largest piece.
  std::vector<size_t> fadj_ptr, start_of;
  std::vector<uint32_t> fadj, piece_of;  // piece_of: the forced piece of each row (its union-find root)
  std::vector<double> fadj_w;
  uint32_t start = 0;
  if (options.forced) {
    const auto& f = *options.forced;
    util::require(f.size() < n, "MstOptions.forced", "a forest over n rows has fewer than n edges");
    std::vector<uint32_t> root(n);
    for (size_t i = 0; i < n; ++i) root[i] = static_cast<uint32_t>(i);
    auto find = [&](uint32_t x) {
      while (root[x] != x) x = root[x] = root[root[x]];
      return x;
    };
    fadj_ptr.assign(n + 1, 0);
    for (const auto& e : f) {
      util::require(e.u < n && e.v < n && e.u != e.v, "MstOptions.forced", "an edge names a row outside the set");
      const uint32_t a = find(e.u), b = find(e.v);
      util::require(a != b, "MstOptions.forced", "the edges hold a cycle (not a forest)");
      root[a] = b;
      ++fadj_ptr[e.u + 1], ++fadj_ptr[e.v + 1];
    }
    for (size_t i = 0; i < n; ++i) fadj_ptr[i + 1] += fadj_ptr[i];
    fadj.resize(2 * f.size());
    fadj_w.resize(2 * f.size());
    std::vector<size_t> fill(fadj_ptr.begin(), fadj_ptr.end() - 1);
    for (const auto& e : f) {
      fadj[fill[e.u]] = e.v, fadj_w[fill[e.u]++] = e.weight;
      fadj[fill[e.v]] = e.u, fadj_w[fill[e.v]++] = e.weight;
    }
    std::vector<uint32_t> size(n, 0);
    piece_of.resize(n);
    for (size_t i = 0; i < n; ++i) ++size[piece_of[i] = find(static_cast<uint32_t>(i))];
    uint32_t best_root = 0;
    for (size_t i = 0; i < n; ++i)
      if (size[i] > size[best_root]) best_root = static_cast<uint32_t>(i);
    for (size_t i = 0; i < n; ++i)
      if (find(static_cast<uint32_t>(i)) == best_root) {
        start = static_cast<uint32_t>(i);
        break;
      }
  }

  // Contiguous row ranges per thread; the start row (row 0 without forced edges) starts the tree.
  std::vector<Partition> parts(T);
  std::vector<uint32_t> pos(n), parent(n, kNone);
  for (int t = 0; t < T; ++t) {
    const size_t lo = n * t / T, hi = n * (t + 1) / T;
    std::vector<uint32_t> rows;
    for (size_t r = lo; r < hi; ++r) rows.push_back(static_cast<uint32_t>(r));
    Partition& p = parts[t];
    p.c.fill(s, rows, mr ? &out.core_distance : nullptr, set.window_pixels);
    p.bestf.assign(p.c.cap, -kInfF);
    p.bestd.assign(p.c.cap, kInf);
    p.id.assign(p.c.cap, kNone);
    for (size_t i = 0; i < rows.size(); ++i) {
      p.bestf[i] = kInfF;
      p.id[i] = rows[i];
      pos[rows[i]] = static_cast<uint32_t>(i);
    }
    p.m = rows.size();
  }
  auto owner_of = [&](size_t r) {
    int t = 0;
    while (static_cast<size_t>(r) >= n * (t + 1) / T) ++t;
    return t;
  };

  SpinBarrier barrier(T);
  std::vector<Candidate> slots(2 * T);
  // Per slot: the thread saw a stop request (util/signals.hpp). Every thread reads every slot
  // after the same barrier, so all of them stop at the same step.
  std::vector<uint8_t> stop_slots(2 * T, 0);
  std::atomic<bool> stopped{false};
  std::vector<Counters> counters(T);
  out.edges.reserve(n - 1);
  const bool filter = options.lower_bound_filter;
  const std::vector<double>& core = out.core_distance;

  auto work = [&](int t) {
    Partition& p = parts[t];
    ExactDistance ex(set, s.sq_norm);
    Counters cnt;  // local: the threads' counters would share a cache line
    float lb[kLanes], tlb[kLanes];
    // Forced pieces: every thread keeps the same queue (the same deterministic steps), so the
    // forced steps need no barrier; a piece's rows are queued when its first row joins.
    std::vector<uint8_t> joined(options.forced ? n : 0, 0);
    std::vector<double> piece_best(options.forced ? n : 0, kInf);  // per piece: least best of its rows here
    std::vector<MstEdge> queue;
    size_t queue_head = 0;
    // A queued row leaves the scan at once: it joins through its forced edge whatever the
    // distances, so no later step needs its best distance. The whole piece is queued when its
    // first row joins (breadth first: the order the steps take its edges in), so a large piece
    // is not scanned by its own rows; the queue is empty then (a new piece starts only at a
    // synchronised step), so the order of the steps is the same as queueing row by row.
    auto join = [&](size_t r) {
      if (!options.forced) return;
      joined[r] = 1;
      auto visit = [&](size_t x) {
        for (size_t k = fadj_ptr[x]; k < fadj_ptr[x + 1]; ++k)
          if (!joined[fadj[k]]) {
            const uint32_t w = fadj[k];
            joined[w] = 1;
            queue.push_back({static_cast<uint32_t>(x), w, fadj_w[k]});
            if (owner_of(w) == t) p.remove_lane(pos[w], pos);
          }
      };
      visit(r);
      for (size_t i = queue_head; i < queue.size(); ++i) visit(queue[i].v);
    };
    size_t u = start, sync = 0;
    bool u_queued = false;  // u joined through a forced edge (its lane is gone already)
    join(u);
    for (size_t iter = 1; iter < n; ++iter) {
      if (!u_queued && owner_of(u) == t) p.remove_lane(pos[u], pos);
      const bool forced_next = queue_head < queue.size();
      ex.load(u);
      const float* uh = &s.hist_norm[u * G];
      const float* ut = &s.texture_sum[u * Gt];
      const double core_u = mr ? core[u] : 0.0;
      const float core_uf = mr ? std::nextafter(static_cast<float>(core_u), -kInfF) : 0.0f;
      cnt.pairs += p.m;
      Candidate mine;
      for (size_t base = 0; base < p.m; base += kLanes) {
        if (filter) {
          lane_bounds_half(p.c.block(base), &p.c.slack[base], uh, ut, G, Gt, inv_pixels, lb, tlb);
          if (mr)
            for (int l = 0; l < kLanes; ++l) lb[l] = std::max(lb[l], std::max(core_uf, p.c.core[base + l]));
        } else {
          for (int l = 0; l < kLanes; ++l) lb[l] = -kInfF, tlb[l] = -kInfF;
        }
        for (uint32_t bits = less_mask(lb, &p.bestf[base]); bits != 0; bits &= bits - 1) {
          const int l = __builtin_ctz(bits);
          const size_t lane = base + l;
          const size_t v = p.id[lane];
          const double best = p.bestd[lane];
          // A forced piece joins whole, through its row nearest to the tree: a row farther than
          // the best row of its piece (in this thread's share) cannot be that row, and its own
          // best distance is not needed after the piece joins. Without this, the rows of a piece
          // far from the tree pass the filter against their own loose best at every step. The
          // piece's best only falls, so the lane's filter takes it (its best distance stays).
          const double piece = options.forced ? piece_best[piece_of[v]] : kInf;
          if (lb[l] >= float_above(piece)) {
            p.bestf[lane] = float_above(piece);
            continue;
          }
          const double h = ex.hist(v);
          ++cnt.hist;
          if (h + tlb[l] >= best) continue;
          if (h + tlb[l] > piece) {
            p.bestf[lane] = float_above(piece);
            continue;
          }
          double d = h + ex.texture(v);
          ++cnt.full;
          if (mr) d = std::max(d, std::max(core_u, core[v]));
          if (d < best) {
            p.bestd[lane] = d;
            // At its floor (0, or its core distance in mutual reachability) nothing can beat d:
            // the lane leaves the filter for good (duplicate windows would pass it every step).
            p.bestf[lane] = d <= (mr ? core[v] : 0.0) ? -kInfF : float_above(d);
            parent[v] = static_cast<uint32_t>(u);
            if (options.forced) piece_best[piece_of[v]] = std::min(piece, d);
          }
        }
        // The chunk's minimum; lanes are scanned only when it can beat (or tie) the best so far.
        Lanes8d lo, hi;
        __builtin_memcpy(&lo, &p.bestd[base], sizeof lo);
        __builtin_memcpy(&hi, &p.bestd[base + 8], sizeof hi);
        const Lanes8d mn8 = lo < hi ? lo : hi;
        double mn = mn8[0];
        for (int l = 1; l < 8; ++l) mn = std::min(mn, mn8[l]);
        if (!forced_next && mn <= mine.value)
          for (int l = 0; l < kLanes; ++l) {
            const Candidate c{p.bestd[base + l], p.id[base + l]};
            if (c.better_than(mine)) mine = c;
          }
      }
      if (forced_next) {
        const MstEdge e = queue[queue_head++];
        u = e.v;
        u_queued = true;
        if (t == 0) out.edges.push_back(e);
        continue;
      }
      // Alternate the slot halves per synchronised step (forced steps do not synchronise), so a
      // thread writing the next step's slot never overwrites one another thread still reads.
      const size_t half = (sync++ & 1) * T;
      Candidate* slot = &slots[half];
      slot[t] = mine;
      stop_slots[half + t] = util::stop_requested() ? 1 : 0;
      barrier.arrive_and_wait();
      if (std::any_of(stop_slots.begin() + half, stop_slots.begin() + half + T, [](uint8_t v) { return v != 0; })) {
        stopped = true;
        break;
      }
      Candidate next;
      for (int k = 0; k < T; ++k)
        if (slot[k].better_than(next)) next = slot[k];
      u = next.row;
      u_queued = false;
      if (t == 0) out.edges.push_back({parent[u], static_cast<uint32_t>(u), next.value});
      join(u);
    }
    counters[t] = cnt;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (stopped)
    throw util::Interrupted("exact MST: stopped by a signal after " + std::to_string(out.edges.size()) + " of " +
                                std::to_string(n - 1) + " edges; no tree was made",
                            util::stop_signal());
  for (const auto& e : out.edges) out.total_weight += e.weight;
  for (const auto& c : counters) {
    out.stats.pairs += c.pairs;
    out.stats.hist_exact += c.hist;
    out.stats.full_exact += c.full;
  }
  out.stats.seconds = clock.seconds();
  return out;
}

}  // namespace wmscene::percepts
