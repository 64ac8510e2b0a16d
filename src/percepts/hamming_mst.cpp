#include "percepts/hamming_mst.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <thread>

#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512VPOPCNTDQ__)
#include <immintrin.h>
#define WMSCENE_MST_AVX512 1
#endif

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
  out.edges.reserve(n - 1);
  // A thread's pick: its outside row of least distance to the tree (ties: the smaller row), the
  // parent that distance is to, and where the row sits in the thread's slice.
  struct Pick {
    int d = kFar;
    uint32_t row = std::numeric_limits<uint32_t>::max();
    uint32_t parent = 0;
    size_t slot = 0;
  };
  std::vector<Pick> slots(2 * static_cast<size_t>(T));
  std::vector<char> stop_slots(2 * static_cast<size_t>(T), 0);
  detail::SpinBarrier barrier(T);
  bool stopped = false;
  auto work = [&](int t) {
    // The thread's rows still outside the tree, word by word, with their least distance to the
    // tree, its parent and their row: a row that joins the tree is swapped out (the last row
    // takes its place), so a step scans the rows left, half of n on average. The order within
    // the slice changes, so every comparison of equal distances goes by row.
    const size_t lo = n * static_cast<size_t>(t) / static_cast<size_t>(T);
    const size_t hi = n * static_cast<size_t>(t + 1) / static_cast<size_t>(T);
    std::array<std::vector<uint64_t>, features::kOrbWords> w;
    std::vector<int32_t> best;
    std::vector<uint32_t> parent, id;
    for (size_t j = std::max<size_t>(lo, 1); j < hi; ++j) {  // row 0 starts the tree
      for (size_t k = 0; k < w.size(); ++k) w[k].push_back(rows[j][k]);
      best.push_back(kFar);
      parent.push_back(0);
      id.push_back(static_cast<uint32_t>(j));
    }
    size_t m = id.size();
    uint32_t u = 0;
    for (size_t step = 1; step < n; ++step) {
      Pick mine;
      const features::OrbBits& x = rows[u];
      const uint64_t *w0 = w[0].data(), *w1 = w[1].data(), *w2 = w[2].data(), *w3 = w[3].data();
      size_t j = 0;
#ifdef WMSCENE_MST_AVX512
      if (m >= 8) {
        const uint64_t* const wv[features::kOrbWords] = {w0, w1, w2, w3};
        const __m512i xv[features::kOrbWords] = {_mm512_set1_epi64(int64_t(x[0])), _mm512_set1_epi64(int64_t(x[1])),
                                                 _mm512_set1_epi64(int64_t(x[2])), _mm512_set1_epi64(int64_t(x[3]))};
        const __m256i from = _mm256_set1_epi32(static_cast<int32_t>(u));
        __m256i lane_d = _mm256_set1_epi32(kFar), lane_id = _mm256_set1_epi32(-1);
        __m256i lane_slot = _mm256_setzero_si256();
        __m256i slot = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        const __m256i eight = _mm256_set1_epi32(8);
        for (; j + 8 <= m; j += 8) {
          const __m512i d64 = features::hamming8(wv, j, xv);
          const __m256i d = _mm512_maskz_cvtepi64_epi32(0xFF, d64);  // maskz: GCC 12 warns on the plain form
          __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(best.data() + j));
          const __mmask8 closer = _mm256_cmplt_epi32_mask(d, b);
          b = _mm256_mask_mov_epi32(b, closer, d);
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(best.data() + j), b);
          _mm256_mask_storeu_epi32(parent.data() + j, closer, from);
          const __m256i r = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(id.data() + j));
          // (distance, row) below the lane's: the lane keeps its least distance's smallest row.
          const __mmask8 less = _mm256_cmplt_epi32_mask(b, lane_d) |
                                (_mm256_cmpeq_epi32_mask(b, lane_d) & _mm256_cmplt_epu32_mask(r, lane_id));
          lane_d = _mm256_mask_mov_epi32(lane_d, less, b);
          lane_id = _mm256_mask_mov_epi32(lane_id, less, r);
          lane_slot = _mm256_mask_mov_epi32(lane_slot, less, slot);
          slot = _mm256_add_epi32(slot, eight);
        }
        alignas(32) int32_t ld[8];
        alignas(32) uint32_t li[8], ls[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(ld), lane_d);
        _mm256_store_si256(reinterpret_cast<__m256i*>(li), lane_id);
        _mm256_store_si256(reinterpret_cast<__m256i*>(ls), lane_slot);
        for (int l = 0; l < 8; ++l)
          if (ld[l] < mine.d || (ld[l] == mine.d && li[l] < mine.row)) mine = {ld[l], li[l], 0, ls[l]};
      }
#endif
      for (; j < m; ++j) {  // the scalar build's whole slice, the vector one's tail
        const int d = __builtin_popcountll(w0[j] ^ x[0]) + __builtin_popcountll(w1[j] ^ x[1]) +
                      __builtin_popcountll(w2[j] ^ x[2]) + __builtin_popcountll(w3[j] ^ x[3]);
        if (d < best[j]) best[j] = d, parent[j] = u;
        if (best[j] < mine.d || (best[j] == mine.d && id[j] < mine.row)) mine = {best[j], id[j], 0, j};
      }
      if (mine.d < kFar) mine.parent = parent[mine.slot];
      // Alternate the slot halves per step so a thread writing the next step's slot never
      // overwrites one another thread still reads.
      const size_t half = (step & 1) * static_cast<size_t>(T);
      slots[half + static_cast<size_t>(t)] = mine;
      stop_slots[half + static_cast<size_t>(t)] = (step & 1023) == 0 && util::stop_requested();
      barrier.arrive_and_wait();
      Pick next;
      int owner = -1;
      bool stop = false;
      for (int k = 0; k < T; ++k) {
        const Pick& p = slots[half + static_cast<size_t>(k)];
        if (p.d < next.d || (p.d == next.d && p.row < next.row)) next = p, owner = k;
        stop = stop || stop_slots[half + static_cast<size_t>(k)];
      }
      if (stop) {
        if (t == 0) stopped = true;
        return;
      }
      u = next.row;
      if (t == 0) out.edges.push_back({next.parent, u, features::bits_distance(next.d)});
      if (owner == t) {  // swap the row out of the slice
        const size_t k = next.slot, last = --m;
        for (auto& words : w) words[k] = words[last];
        best[k] = best[last];
        parent[k] = parent[last];
        id[k] = id[last];
      }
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
