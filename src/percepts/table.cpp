#include "percepts/table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "util/error.hpp"

namespace wmscene::percepts {

std::string default_percept_name(int id) {
  char name[32];
  std::snprintf(name, sizeof name, "percept_%02d", id);
  return name;
}

std::vector<Percept> percept_table(const features::FeatureSet& set, const std::vector<int>& labels,
                                   const std::vector<int>& frame_of, const std::vector<std::array<float, 3>>& bgr_mean) {
  const size_t n = set.rows();
  util::require(labels.size() == n, "percept_table: labels", "length " + std::to_string(labels.size()) +
                                                                  " differs from the rows (" + std::to_string(n) + ")");
  util::require(frame_of.empty() || frame_of.size() == n, "percept_table: frame_of", "length differs from the rows");
  util::require(bgr_mean.empty() || bgr_mean.size() == n, "percept_table: bgr_mean", "length differs from the rows");
  int P = 0;
  for (int l : labels) {
    util::require(l >= 0, "percept_table: labels", "negative label");
    P = std::max(P, l);
  }
  std::vector<Percept> table(P);
  std::vector<std::vector<size_t>> members(P);
  for (size_t r = 0; r < n; ++r)
    if (labels[r] > 0) members[labels[r] - 1].push_back(r);
  const int T = set.texture_dims;
  std::vector<double> mean_hist(set.hist_bins), mean_tex(T);
  for (int k = 0; k < P; ++k) {
    Percept& info = table[k];
    info.id = k + 1;
    info.name = default_percept_name(info.id);
    info.size = static_cast<int64_t>(members[k].size());
    if (members[k].empty()) continue;
    double mean_bgr[3] = {0, 0, 0};
    for (size_t r : members[k]) {
      if (!frame_of.empty()) info.frames.push_back(frame_of[r]);
      if (!bgr_mean.empty())
        for (int c = 0; c < 3; ++c) mean_bgr[c] += bgr_mean[r][c];
    }
    std::sort(info.frames.begin(), info.frames.end());
    info.frames.erase(std::unique(info.frames.begin(), info.frames.end()), info.frames.end());
    if (!bgr_mean.empty())
      for (int c = 0; c < 3; ++c)
        info.bgr[c] = static_cast<uint8_t>(std::lround(std::clamp(mean_bgr[c] / static_cast<double>(info.size), 0.0, 255.0)));

    // Mean vector (histogram in count units), then the member nearest to it.
    std::fill(mean_hist.begin(), mean_hist.end(), 0.0);
    std::fill(mean_tex.begin(), mean_tex.end(), 0.0);
    for (size_t r : members[k]) {
      for (int64_t j = set.hist_indptr[r]; j < set.hist_indptr[r + 1]; ++j) mean_hist[set.hist_indices[j]] += set.hist_counts[j];
      const float* t = set.texture_row(r);
      for (int d = 0; d < T; ++d) mean_tex[d] += t[d];
    }
    double mean_sq = 0.0;
    for (double& h : mean_hist) {
      h /= static_cast<double>(info.size);
      mean_sq += h * h;
    }
    for (double& t : mean_tex) t /= static_cast<double>(info.size);
    double best = std::numeric_limits<double>::infinity();
    for (size_t r : members[k]) {
      double sq = mean_sq;
      for (int64_t j = set.hist_indptr[r]; j < set.hist_indptr[r + 1]; ++j) {
        const double c = set.hist_counts[j], m = mean_hist[set.hist_indices[j]];
        sq += (c - m) * (c - m) - m * m;
      }
      const float* t = set.texture_row(r);
      double tl1 = 0.0;
      for (int d = 0; d < T; ++d) tl1 += std::fabs(t[d] - mean_tex[d]);
      const double dist = std::sqrt(std::max(0.0, sq)) / set.window_pixels + tl1;
      if (dist < best) {
        best = dist;
        info.exemplar = static_cast<int64_t>(r);
      }
    }
  }
  return table;
}

}  // namespace wmscene::percepts
