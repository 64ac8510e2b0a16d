#include "percepts/hamming_mst.hpp"

#include <algorithm>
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
  // best[j]: row j's least distance to the tree so far; -1 once j is in the tree, so "d <
  // best[j]" (signed) never updates a tree row and, read unsigned, -1 is above every distance and
  // kFar: a pick (least unsigned value below kFar) never takes a tree row.
  constexpr int kFar = std::numeric_limits<int>::max();
  std::vector<int32_t> best(n, kFar);
  std::vector<uint32_t> parent(n, 0);
  best[0] = -1;
  const features::BitsTable table(rows);  // word by word: 8 rows a step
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
    const uint64_t* w0 = table.words(0);
    const uint64_t* w1 = table.words(1);
    const uint64_t* w2 = table.words(2);
    const uint64_t* w3 = table.words(3);
    for (size_t step = 1; step < n; ++step) {
      Pick mine;
      const features::OrbBits& x = rows[u];
      size_t j = lo;
#ifdef WMSCENE_MST_AVX512
      if (hi - lo >= 8) {
        const __m512i x0 = _mm512_set1_epi64(int64_t(x[0])), x1 = _mm512_set1_epi64(int64_t(x[1]));
        const __m512i x2 = _mm512_set1_epi64(int64_t(x[2])), x3 = _mm512_set1_epi64(int64_t(x[3]));
        const __m256i from = _mm256_set1_epi32(static_cast<int32_t>(u));
        __m256i lane_d = _mm256_set1_epi32(kFar), lane_row = _mm256_setzero_si256();
        __m256i row = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        row = _mm256_add_epi32(row, _mm256_set1_epi32(static_cast<int32_t>(lo)));
        const __m256i eight = _mm256_set1_epi32(8);
        for (; j + 8 <= hi; j += 8) {
          const __m512i d64 = _mm512_add_epi64(
              _mm512_add_epi64(_mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w0 + j), x0)),
                               _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w1 + j), x1))),
              _mm512_add_epi64(_mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w2 + j), x2)),
                               _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w3 + j), x3))));
          const __m256i d = _mm512_maskz_cvtepi64_epi32(0xFF, d64);  // maskz: GCC 12 warns on the plain form
          __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(best.data() + j));
          const __mmask8 closer = _mm256_cmplt_epi32_mask(d, b);  // signed: tree rows (-1) never
          b = _mm256_mask_mov_epi32(b, closer, d);
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(best.data() + j), b);
          _mm256_mask_storeu_epi32(parent.data() + j, closer, from);
          const __mmask8 less = _mm256_cmplt_epu32_mask(b, lane_d);  // unsigned: tree rows are above kFar
          lane_d = _mm256_mask_mov_epi32(lane_d, less, b);
          lane_row = _mm256_mask_mov_epi32(lane_row, less, row);
          row = _mm256_add_epi32(row, eight);
        }
        alignas(32) uint32_t ld[8], lr[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(ld), lane_d);
        _mm256_store_si256(reinterpret_cast<__m256i*>(lr), lane_row);
        for (int l = 0; l < 8; ++l)  // each lane kept its smallest row of its least distance
          if (int(ld[l]) < mine.d || (int(ld[l]) == mine.d && ld[l] != uint32_t(kFar) && lr[l] < mine.row))
            mine = {int(ld[l]), lr[l]};
      }
#endif
      for (; j < hi; ++j) {  // the scalar build's whole range, the vector one's tail (larger rows)
        const int d = __builtin_popcountll(w0[j] ^ x[0]) + __builtin_popcountll(w1[j] ^ x[1]) +
                      __builtin_popcountll(w2[j] ^ x[2]) + __builtin_popcountll(w3[j] ^ x[3]);
        if (d < best[j]) best[j] = d, parent[j] = static_cast<uint32_t>(u);
        if (uint32_t(best[j]) < uint32_t(mine.d)) mine = {best[j], j};  // rows ascend: ties keep the smaller row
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
      // The edge first (thread 0 reads parent[u] before its owner marks u; no thread writes
      // parent[u] again once u is picked), then the mark, by the owner only.
      if (t == 0) out.edges.push_back({parent[u], static_cast<uint32_t>(u), features::bits_distance(next.d)});
      if (u >= lo && u < hi) best[u] = -1;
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
