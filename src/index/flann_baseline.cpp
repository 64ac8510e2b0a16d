#include "index/flann_baseline.hpp"

#include <cmath>

#include <flann/flann.hpp>

#include "util/error.hpp"

namespace wmscene::index {

void FlannOptions::Check() const {
  util::require(branching >= 2, "FlannOptions.branching", "must be at least 2");
  util::require(leaf_size >= 1, "FlannOptions.leaf_size", "must be at least 1");
  util::require(trees >= 1, "FlannOptions.trees", "must be at least 1");
  util::require(checks >= 1, "FlannOptions.checks", "must be at least 1");
}

namespace {
thread_local uint32_t g_distance_calls = 0;

// L2 over the first `hist_dims` values + L1 over the rest (the DESIGN.md distance on the
// reduced dense form). Counts calls per thread.
struct MixedDistance {
  typedef bool is_vector_space_distance;
  typedef float ElementType;
  typedef float ResultType;
  size_t hist_dims = 0;
  template <typename It1, typename It2>
  ResultType operator()(It1 a, It2 b, size_t size, ResultType /*worst*/ = -1) const {
    ++g_distance_calls;
    float sq = 0.0f, l1 = 0.0f;
    for (size_t k = 0; k < hist_dims; ++k) {
      const float d = a[k] - b[k];
      sq += d * d;
    }
    for (size_t k = hist_dims; k < size; ++k) l1 += std::fabs(a[k] - b[k]);
    return std::sqrt(sq) + l1;
  }
};
}  // namespace

struct FlannBaseline::Impl {
  std::shared_ptr<const features::FeatureSet> db;
  std::vector<int> labels;
  FlannOptions options;
  std::vector<int32_t> slot;  // bin -> reduced column, -1 when no database row uses it
  size_t hist_dims = 0, dims = 0;
  std::vector<float> data;
  std::unique_ptr<flann::HierarchicalClusteringIndex<MixedDistance>> index;

  void densify(const features::FeatureSet& s, size_t r, float* out) const {
    std::fill(out, out + dims, 0.0f);
    double residual = 0.0;
    for (int64_t k = s.hist_indptr[r]; k < s.hist_indptr[r + 1]; ++k) {
      const float v = s.hist_value(k);
      const int32_t c = slot[s.hist_indices[k]];
      if (c >= 0) out[c] = v;
      else residual += double(v) * v;
    }
    out[hist_dims - 1] = static_cast<float>(std::sqrt(residual));
    const float* t = s.texture_row(r);
    std::copy(t, t + s.texture_dims, out + hist_dims);
  }
};

FlannBaseline::FlannBaseline(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                             const FlannOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  Impl& m = *impl_;
  m.db = std::move(db);
  m.labels = std::move(labels);
  m.options = options;
  util::require(m.labels.size() == m.db->rows(), "FlannBaseline labels", "length differs from the database rows");
  m.slot.assign(m.db->hist_bins, -1);
  int32_t next = 0;
  for (int32_t b : m.db->hist_indices)
    if (m.slot[b] < 0) m.slot[b] = 0;
  for (auto& s : m.slot)
    if (s == 0) s = next++;
  m.hist_dims = static_cast<size_t>(next) + 1;  // + residual
  m.dims = m.hist_dims + m.db->texture_dims;
  const size_t n = m.db->rows();
  m.data.resize(n * m.dims);
  for (size_t r = 0; r < n; ++r) m.densify(*m.db, r, &m.data[r * m.dims]);
  for (size_t r = 0; r < n; ++r) m.data[r * m.dims + m.hist_dims - 1] = 0.0f;
  flann::seed_random(options.seed);
  MixedDistance dist;
  dist.hist_dims = m.hist_dims;
  flann::Matrix<float> mat(m.data.data(), n, m.dims);
  m.index = std::make_unique<flann::HierarchicalClusteringIndex<MixedDistance>>(
      mat, flann::HierarchicalClusteringIndexParams(options.branching, flann::FLANN_CENTERS_RANDOM, options.trees,
                                                    options.leaf_size),
      dist);
  m.index->buildIndex();
}

FlannBaseline::~FlannBaseline() = default;

size_t FlannBaseline::dense_dims() const { return impl_->dims; }

Neighbour FlannBaseline::search(const features::FeatureSet& q, size_t row) const {
  return search(q, row, impl_->options.checks);
}

Neighbour FlannBaseline::search(const features::FeatureSet& q, size_t row, int checks) const {
  const Impl& m = *impl_;
  thread_local std::vector<float> buf;
  buf.resize(m.dims);
  m.densify(q, row, buf.data());
  g_distance_calls = 0;
  size_t idx = 0;
  float d = 0.0f;
  flann::KNNSimpleResultSet<float> result(1);
  result.clear();
  m.index->findNeighbors(result, buf.data(), flann::SearchParams(checks));
  result.copy(&idx, &d, 1);
  Neighbour nb;
  nb.index = static_cast<int64_t>(idx);
  nb.distance = d;
  nb.label = m.labels[idx];
  nb.distance_computations = g_distance_calls;
  return nb;
}

}  // namespace wmscene::index
