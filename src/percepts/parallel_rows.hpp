// Rows split among threads in chunks of 64, shared by the row-parallel scans of the percept
// stage (the approximate MST's kNN rounds, the distinctive-row count). Each row is written by
// one thread only, so a result does not depend on the number of threads.
#pragma once
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "util/error.hpp"
#include "util/signals.hpp"

namespace wmscene::percepts::detail {

// Rows begin .. end - 1: make() gives each thread its worker (with its own scratch state), called
// as work(first, last) on a chunk; returns the sum of the workers' counts. A stop request
// (util/signals.hpp) ends the scan within 64 rows a thread and throws util::Interrupted with
// what + ": stopped by a signal; " + lost.
template <class Make>
uint64_t parallel_rows(size_t begin, size_t end, int threads, Make make, const std::string& what,
                       const std::string& lost) {
  const size_t n = end > begin ? end - begin : 0;
  const int T = std::max(1, std::min<int>(threads, static_cast<int>(n / 64)));
  std::vector<uint64_t> counts(static_cast<size_t>(T), 0);
  std::atomic<size_t> next{begin};
  auto run = [&](int t) {
    auto work = make();
    for (;;) {
      const size_t first = next.fetch_add(64);
      if (first >= end || util::stop_requested()) break;
      counts[static_cast<size_t>(t)] += work(first, std::min(end, first + 64));
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& p : pool) p.join();
  if (util::stop_requested()) throw util::Interrupted(what + ": stopped by a signal; " + lost, util::stop_signal());
  return std::accumulate(counts.begin(), counts.end(), uint64_t{0});
}

// Every row, 0 .. n - 1.
template <class Make>
uint64_t parallel_rows(size_t n, int threads, Make make, const std::string& what, const std::string& lost) {
  return parallel_rows(0, n, threads, make, what, lost);
}

}  // namespace wmscene::percepts::detail
