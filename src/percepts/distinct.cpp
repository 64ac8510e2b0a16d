#include "percepts/distinct.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>

#include "percepts/bounds.hpp"
#include "util/log.hpp"
#include "util/error.hpp"
#include "util/signals.hpp"

namespace wmscene::percepts {

void DistinctOptions::Check() const {
  util::require(std::isfinite(ratio) && ratio >= 1.0 && ratio <= 100.0, "--distinct-ratio", "must be in [1, 100]");
  util::require(max_df > 0.0 && max_df <= 1.0, "--distinct-df", "must be a share in (0, 1]");
  util::require(threads >= 1 && threads <= 256, "--threads", "must be in 1..256");
}

int32_t distinct_limit(size_t frames, double max_df) {
  const double other = frames > 0 ? double(frames - 1) : 0.0;
  return std::max<int32_t>(1, static_cast<int32_t>(std::floor(max_df * other + 1e-9)));
}

std::vector<size_t> distinct_rows(const std::vector<int32_t>& counts, size_t frames, double max_df) {
  const int32_t limit = distinct_limit(frames, max_df);
  std::vector<size_t> out;
  for (size_t r = 0; r < counts.size(); ++r)
    if (counts[r] >= 1 && counts[r] <= limit) out.push_back(r);
  return out;
}

std::vector<int32_t> matching_frames(const features::FeatureSet& set, const std::vector<int32_t>& frame_of,
                                     const DistinctOptions& options) {
  options.Check();
  const size_t n = set.rows();
  util::require(frame_of.size() == n, "distinct rows", "one frame per row (" + std::to_string(frame_of.size()) +
                                                           " frames for " + std::to_string(n) + " rows)");
  int32_t frames = 0;
  for (int32_t f : frame_of) {
    util::require(f >= 0, "distinct rows", "negative frame index");
    frames = std::max(frames, f + 1);
  }
  std::vector<std::vector<uint32_t>> rows_of(static_cast<size_t>(frames));
  for (size_t r = 0; r < n; ++r) rows_of[static_cast<size_t>(frame_of[r])].push_back(static_cast<uint32_t>(r));
  // The MST's lower bound (bounds.hpp), 16 rows of a frame at a time, skips the rows that can
  // neither lower their frame's minimum nor come within ratio x d1; frames nearest in index
  // first (where a sequence's best match usually is), so that d1 is small early.
  const BoundSummaries sum = summarise(set, 32, set.texture_dims > 0 ? std::min(16, set.texture_dims) : 16);
  std::vector<detail::Columns> cols(static_cast<size_t>(frames));
  for (size_t g = 0; g < cols.size(); ++g) cols[g].fill(sum, rows_of[g], nullptr);
  const float inv_pixels = 1.0f / float(set.window_pixels);
  const int G = sum.hist_groups, Gt = sum.texture_groups;
  std::vector<int32_t> counts(n, 0);
  std::atomic<uint64_t> exact{0};
  const int T = std::max(1, std::min<int>(options.threads, static_cast<int>(n / 64)));
  std::atomic<size_t> next{0};
  auto run = [&]() {
    std::vector<double> nearest(static_cast<size_t>(frames));
    ExactDistance dist(set, sum.sq_norm);
    float lb[detail::kLanes], tlb[detail::kLanes];
    uint64_t computed = 0;
    for (;;) {
      const size_t first = next.fetch_add(64);
      if (first >= n || util::stop_requested()) break;
      for (size_t r = first; r < std::min(n, first + 64); ++r) {
        std::fill(nearest.begin(), nearest.end(), std::numeric_limits<double>::infinity());
        const int32_t own = frame_of[r];
        dist.load(r);
        const float* uh = &sum.hist_norm[r * static_cast<size_t>(G)];
        const float* ut = &sum.texture_sum[r * static_cast<size_t>(Gt)];
        double d1 = std::numeric_limits<double>::infinity();
        for (int32_t step = 1; step < frames; ++step)
          for (const int32_t g : {own - step, own + step}) {
            if (g < 0 || g >= frames) continue;
            double& m = nearest[static_cast<size_t>(g)];
            const std::vector<uint32_t>& rows = rows_of[static_cast<size_t>(g)];
            const detail::Columns& c = cols[static_cast<size_t>(g)];
            for (size_t base = 0; base < rows.size(); base += detail::kLanes) {
              // An exact distance only where the bound is below both limits (rounded up: a
              // few more exact distances, never a missed one).
              const float thr = detail::float_above(std::min(m, options.ratio * d1));
              detail::lane_bounds(c.block(base), uh, ut, G, Gt, inv_pixels, lb, tlb);
              const size_t lanes = std::min<size_t>(detail::kLanes, rows.size() - base);
              for (size_t l = 0; l < lanes; ++l) {
                if (!(lb[l] < thr)) continue;
                const double d = dist.distance(rows[base + l]);
                ++computed;
                if (d < m) m = d;
                if (d < d1) d1 = d;
              }
            }
          }
        if (!std::isfinite(d1)) continue;  // no other frame
        const double bound = options.ratio * d1;
        int32_t c = 0;
        for (double d : nearest) c += d <= bound;
        counts[r] = c;
      }
    }
    exact += computed;
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(run);
  run();
  for (auto& p : pool) p.join();
  if (util::stop_requested())
    throw util::Interrupted("distinct rows: stopped by a signal; no percepts were made", util::stop_signal());
  util::log().debug("distinct: {} exact distances for {} rows ({:.1f}% of the pairs)", exact.load(), n,
                    100.0 * double(exact.load()) / std::max(1.0, double(n) * double(n)));
  return counts;
}

}  // namespace wmscene::percepts
