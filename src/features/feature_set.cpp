#include "features/feature_set.hpp"

#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>

#include "util/error.hpp"

namespace wmscene::features {

void FeatureSet::append(const FeatureSet& o) {
  if (o.hist_bins != hist_bins || o.texture_dims != texture_dims || o.window_pixels != window_pixels)
    throw util::Error("FeatureSet::append: feature layouts differ");
  const int64_t base = hist_indptr.back();
  for (size_t r = 1; r < o.hist_indptr.size(); ++r) hist_indptr.push_back(base + o.hist_indptr[r]);
  hist_indices.insert(hist_indices.end(), o.hist_indices.begin(), o.hist_indices.end());
  hist_counts.insert(hist_counts.end(), o.hist_counts.begin(), o.hist_counts.end());
  texture.insert(texture.end(), o.texture.begin(), o.texture.end());
}

RowGroups group_equal_rows(const FeatureSet& s) {
  const size_t n = s.rows();
  const int t = s.texture_dims;
  auto same = [&](size_t a, size_t b) {
    const int64_t la = s.hist_indptr[a + 1] - s.hist_indptr[a];
    if (la != s.hist_indptr[b + 1] - s.hist_indptr[b]) return false;
    for (int64_t k = 0; k < la; ++k)
      if (s.hist_indices[static_cast<size_t>(s.hist_indptr[a] + k)] != s.hist_indices[static_cast<size_t>(s.hist_indptr[b] + k)] ||
          s.hist_counts[static_cast<size_t>(s.hist_indptr[a] + k)] != s.hist_counts[static_cast<size_t>(s.hist_indptr[b] + k)])
        return false;
    return t == 0 || std::memcmp(s.texture_row(a), s.texture_row(b), sizeof(float) * static_cast<size_t>(t)) == 0;
  };
  auto hash = [&](size_t r) {
    uint64_t h = 1469598103934665603ull;  // FNV-1a over the row's bytes
    auto mix = [&](const void* p, size_t bytes) {
      const auto* c = static_cast<const unsigned char*>(p);
      for (size_t i = 0; i < bytes; ++i) h = (h ^ c[i]) * 1099511628211ull;
    };
    const auto from = static_cast<size_t>(s.hist_indptr[r]), to = static_cast<size_t>(s.hist_indptr[r + 1]);
    mix(s.hist_indices.data() + from, (to - from) * sizeof(int32_t));
    mix(s.hist_counts.data() + from, (to - from) * sizeof(uint16_t));
    if (t > 0) mix(s.texture_row(r), sizeof(float) * static_cast<size_t>(t));
    return h;
  };
  RowGroups g;
  g.of.resize(n);
  std::unordered_map<uint64_t, std::vector<uint32_t>> by_hash;
  for (size_t r = 0; r < n; ++r) {
    auto& candidates = by_hash[hash(r)];
    uint32_t found = UINT32_MAX;
    for (uint32_t c : candidates)
      if (same(g.first[c], r)) { found = c; break; }
    if (found == UINT32_MAX) {
      found = static_cast<uint32_t>(g.first.size());
      g.first.push_back(r);
      candidates.push_back(found);
    }
    g.of[r] = found;
  }
  return g;
}

FeatureSet FeatureSet::subset(const std::vector<size_t>& rows_wanted) const {
  FeatureSet s;
  s.hist_bins = hist_bins;
  s.texture_dims = texture_dims;
  s.window_pixels = window_pixels;
  s.hist_indptr.reserve(rows_wanted.size() + 1);
  for (size_t r : rows_wanted) {
    for (int64_t k = hist_indptr[r]; k < hist_indptr[r + 1]; ++k) {
      s.hist_indices.push_back(hist_indices[k]);
      s.hist_counts.push_back(hist_counts[k]);
    }
    s.hist_indptr.push_back(static_cast<int64_t>(s.hist_indices.size()));
    s.texture.insert(s.texture.end(), texture_row(r), texture_row(r) + texture_dims);
  }
  return s;
}

void FeatureSet::Check(const std::string& where) const {
  auto bad = [&](const std::string& field, const std::string& why) {
    throw util::InputError(where + ": " + field + ": " + why);
  };
  if (hist_bins <= 0) bad("hist_bins", "must be positive");
  if (texture_dims < 0) bad("texture_dims", "must not be negative");
  if (window_pixels <= 0) bad("window_pixels", "must be positive");
  if (hist_indptr.empty() || hist_indptr.front() != 0) bad("hist_indptr", "must start with 0");
  const size_t n = rows();
  if (static_cast<size_t>(hist_indptr.back()) != hist_indices.size()) bad("hist_indptr", "last entry does not equal the number of indices");
  if (hist_counts.size() != hist_indices.size()) bad("hist_values", "length differs from hist_indices");
  if (texture.size() != n * static_cast<size_t>(texture_dims)) bad("texture", "shape is not windows x T");
  for (size_t r = 0; r < n; ++r) {
    const int64_t b = hist_indptr[r], e = hist_indptr[r + 1];
    if (e < b) bad("hist_indptr", "decreases at row " + std::to_string(r));
    if (e > static_cast<int64_t>(hist_indices.size())) bad("hist_indptr", "runs past the indices at row " + std::to_string(r));
    int64_t sum = 0;
    for (int64_t k = b; k < e; ++k) {
      if (hist_indices[k] < 0 || hist_indices[k] >= hist_bins) bad("hist_indices", "bin out of range at row " + std::to_string(r));
      if (k > b && hist_indices[k] <= hist_indices[k - 1]) bad("hist_indices", "not ascending at row " + std::to_string(r));
      if (hist_counts[k] == 0) bad("hist_values", "zero stored at row " + std::to_string(r));
      sum += hist_counts[k];
    }
    if (sum > window_pixels) bad("hist_values", "row " + std::to_string(r) + " sums above 1");
  }
  for (float t : texture)
    if (!std::isfinite(t) || t < 0.0f) bad("texture", "holds a negative, NaN or infinite value");
}

}  // namespace wmscene::features
