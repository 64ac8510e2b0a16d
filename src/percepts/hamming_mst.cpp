#include "percepts/hamming_mst.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "percepts/spin_barrier.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"

namespace wmscene::percepts {

Mst hamming_spanning_tree(const std::vector<features::OrbBits>& rows, int threads) {
  util::require(threads >= 1 && threads <= 256, "hamming_spanning_tree", "threads must be in 1..256");
  util::require(rows.size() < std::numeric_limits<uint32_t>::max(), "hamming_spanning_tree", "more rows than 2^32 - 1");
  Mst out;
  const size_t n = rows.size();
  if (n < 2) return out;
  // Below a few thousand rows a step is shorter than a barrier.
  const int T = static_cast<int>(std::clamp<size_t>(n / 4096, 1, static_cast<size_t>(threads)));
  constexpr int kFar = std::numeric_limits<int>::max();
  std::vector<int> best(n, kFar);
  std::vector<uint32_t> parent(n, 0);
  std::vector<char> in(n, 0);
  in[0] = 1;
  out.edges.reserve(n - 1);
  struct Pick {
    int d = kFar;
    size_t row = std::numeric_limits<size_t>::max();
  };
  std::vector<Pick> slots(2 * static_cast<size_t>(T));
  std::vector<char> stop_slots(2 * static_cast<size_t>(T), 0);
  detail::SpinBarrier barrier(T);
  bool stopped = false;
  auto work = [&](int t) {
    const size_t lo = n * static_cast<size_t>(t) / static_cast<size_t>(T);
    const size_t hi = n * static_cast<size_t>(t + 1) / static_cast<size_t>(T);
    size_t u = 0;
    for (size_t step = 1; step < n; ++step) {
      Pick mine;
      const features::OrbBits& x = rows[u];
      for (size_t j = lo; j < hi; ++j) {
        if (in[j]) continue;
        const int d = features::hamming(x, rows[j]);
        if (d < best[j]) best[j] = d, parent[j] = static_cast<uint32_t>(u);
        if (best[j] < mine.d) mine = {best[j], j};  // rows ascend: ties keep the smaller row
      }
      // Alternate the slot halves per step so a thread writing the next step's slot never
      // overwrites one another thread still reads.
      const size_t half = (step & 1) * static_cast<size_t>(T);
      slots[half + static_cast<size_t>(t)] = mine;
      stop_slots[half + static_cast<size_t>(t)] = (step & 1023) == 0 && util::stop_requested();
      barrier.arrive_and_wait();
      Pick next;
      bool stop = false;
      for (int k = 0; k < T; ++k) {
        const Pick& p = slots[half + static_cast<size_t>(k)];
        if (p.d < next.d || (p.d == next.d && p.row < next.row)) next = p;
        stop = stop || stop_slots[half + static_cast<size_t>(k)];
      }
      if (stop) {
        if (t == 0) stopped = true;
        return;
      }
      u = next.row;
      if (u >= lo && u < hi) in[u] = 1;  // only its owner reads in[u]
      if (t == 0) out.edges.push_back({parent[u], static_cast<uint32_t>(u), features::bits_distance(next.d)});
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (stopped)
    throw util::Interrupted("keypoint MST: stopped by a signal after " + std::to_string(out.edges.size()) + " of " +
                                std::to_string(n - 1) + " edges; no tree was made",
                            util::stop_signal());
  for (const auto& e : out.edges) out.total_weight += e.weight;
  out.stats.pairs = static_cast<uint64_t>(n) * (n - 1) / 2;
  return out;
}

}  // namespace wmscene::percepts
