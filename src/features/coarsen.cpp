#include "features/coarsen.hpp"

#include <algorithm>
#include <limits>
#include <map>

#include "util/error.hpp"

namespace wmscene::features {

std::string CoarsenOptions::describe() const {
  return "merge=" + std::to_string(h_merge) + "x" + std::to_string(s_merge) + "x" + std::to_string(v_merge) +
         " soft=" + (soft_axes.empty() ? std::string("none") : soft_axes) + (achromatic ? " achromatic" : "");
}

void CoarsenOptions::Check(const FeatureParams& p) const {
  util::require(h_merge >= 1 && p.h_bins % h_merge == 0, "CoarsenOptions.h_merge",
                "must be >= 1 and divide h_bins (" + std::to_string(p.h_bins) + ")");
  util::require(s_merge >= 1 && p.s_bins % s_merge == 0, "CoarsenOptions.s_merge",
                "must be >= 1 and divide s_bins (" + std::to_string(p.s_bins) + ")");
  util::require(v_merge >= 1 && p.v_bins % v_merge == 0, "CoarsenOptions.v_merge",
                "must be >= 1 and divide v_bins (" + std::to_string(p.v_bins) + ")");
  for (size_t i = 0; i < soft_axes.size(); ++i) {
    const char c = soft_axes[i];
    util::require(c == 'h' || c == 's' || c == 'v', "CoarsenOptions.soft_axes", "may only hold the letters h, s, v");
    util::require(soft_axes.find(c) == i, "CoarsenOptions.soft_axes", "names an axis twice");
  }
}

FeatureSet coarsen(const FeatureSet& set, const FeatureParams& p, const CoarsenOptions& o) {
  o.Check(p);
  util::require(set.hist_bins == p.hist_bins(), "coarsen", "the set's hist_bins do not match the parameters");
  const int H = p.h_bins / o.h_merge, S = p.s_bins / o.s_merge, V = p.v_bins / o.v_merge;
  const bool sh = o.soft_axes.find('h') != std::string::npos, ss = o.soft_axes.find('s') != std::string::npos,
             sv = o.soft_axes.find('v') != std::string::npos;
  int64_t scale = 1;
  for (size_t i = 0; i < o.soft_axes.size(); ++i) scale *= 4;
  util::require(int64_t(set.window_pixels) * scale <= std::numeric_limits<uint16_t>::max(), "coarsen",
                "window too large for soft counts");
  FeatureSet out;
  out.hist_bins = H * S * V;
  out.texture_dims = set.texture_dims;
  out.window_pixels = static_cast<int>(set.window_pixels * scale);
  out.texture = set.texture;
  out.hist_indptr.reserve(set.hist_indptr.size());
  std::map<int32_t, int64_t> acc;  // sparse row accumulator, ascending bins
  // One axis' (1, 2, 1) spread: weight by offset -1, 0, +1.
  auto spread = [](int x, int n, bool wrap, int off) -> int {
    int y = x + off;
    if (wrap) return (y + n) % n;
    return (y < 0 || y >= n) ? x : y;  // edge: the neighbour's share stays in x
  };
  for (size_t r = 0; r < set.rows(); ++r) {
    acc.clear();
    for (int64_t k = set.hist_indptr[r]; k < set.hist_indptr[r + 1]; ++k) {
      const int b = set.hist_indices[static_cast<size_t>(k)];
      const int64_t c = set.hist_counts[static_cast<size_t>(k)];
      const int s = ((b / p.v_bins) % p.s_bins) / o.s_merge, v = (b % p.v_bins) / o.v_merge;
      const int h = o.achromatic && s == 0 ? 0 : (b / (p.s_bins * p.v_bins)) / o.h_merge;
      for (int dh = sh ? -1 : 0; dh <= (sh ? 1 : 0); ++dh)
        for (int ds = ss ? -1 : 0; ds <= (ss ? 1 : 0); ++ds)
          for (int dv = sv ? -1 : 0; dv <= (sv ? 1 : 0); ++dv) {
            const int64_t w = (sh ? (dh == 0 ? 2 : 1) : 1) * (ss ? (ds == 0 ? 2 : 1) : 1) * (sv ? (dv == 0 ? 2 : 1) : 1);
            const int hh = spread(h, H, true, dh), s2 = spread(s, S, false, ds), v2 = spread(v, V, false, dv);
            acc[(hh * S + s2) * V + v2] += c * w;
          }
    }
    for (const auto& [bin, c] : acc) {
      out.hist_indices.push_back(bin);
      out.hist_counts.push_back(static_cast<uint16_t>(c));
    }
    out.hist_indptr.push_back(static_cast<int64_t>(out.hist_indices.size()));
  }
  return out;
}

}  // namespace wmscene::features
