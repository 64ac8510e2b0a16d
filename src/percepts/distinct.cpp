#include "percepts/distinct.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "percepts/bounds.hpp"
#include "percepts/parallel_rows.hpp"
#include "util/log.hpp"
#include "util/error.hpp"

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
  const uint64_t exact = detail::parallel_rows(
      n, options.threads,
      [&] {
        return [&, nearest = std::vector<double>(static_cast<size_t>(frames)),
                dist = ExactDistance(set, sum.sq_norm)](size_t first, size_t last) mutable {
          uint64_t computed = 0;
          float lb[detail::kLanes], tlb[detail::kLanes];
          // m: the frame's nearest distance so far; d1: the nearest of every frame so far.
          auto scan_frame = [&](size_t r, size_t g, double& d1) {
            double& m = nearest[g];
            const std::vector<uint32_t>& rows = rows_of[g];
            const float* uh = &sum.hist_norm[r * static_cast<size_t>(G)];
            const float* ut = &sum.texture_sum[r * static_cast<size_t>(Gt)];
            for (size_t base = 0; base < rows.size(); base += detail::kLanes) {
              // An exact distance only where the bound is below both limits (rounded up: a
              // few more exact distances, never a missed one).
              const float thr = detail::float_above(std::min(m, options.ratio * d1));
              detail::lane_bounds(cols[g].block(base), uh, ut, G, Gt, inv_pixels, lb, tlb);
              const size_t lanes = std::min<size_t>(detail::kLanes, rows.size() - base);
              for (size_t l = 0; l < lanes; ++l) {
                if (!(lb[l] < thr)) continue;
                const double d = dist.distance(rows[base + l]);
                ++computed;
                m = std::min(m, d);
                d1 = std::min(d1, d);
              }
            }
          };
          for (size_t r = first; r < last; ++r) {
            std::fill(nearest.begin(), nearest.end(), std::numeric_limits<double>::infinity());
            dist.load(r);
            const int32_t own = frame_of[r];
            double d1 = std::numeric_limits<double>::infinity();
            for (int32_t step = 1; step < frames; ++step)
              for (const int32_t g : {own - step, own + step})
                if (g >= 0 && g < frames) scan_frame(r, static_cast<size_t>(g), d1);
            if (!std::isfinite(d1)) continue;  // no other frame
            int32_t c = 0;
            for (double d : nearest) c += d <= options.ratio * d1;
            counts[r] = c;
          }
          return computed;
        };
      },
      "distinct rows", "no percepts were made");
  util::log().debug("distinct: {} exact distances for {} rows ({:.1f}% of the pairs)", exact, n,
                    100.0 * double(exact) / std::max(1.0, double(n) * double(n)));
  return counts;
}

}  // namespace wmscene::percepts
