#include "index/nearest.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "util/error.hpp"

namespace wmscene::index {

namespace {
// Per-thread scatter of the loaded query row.
// (Copies of the touched bins and the texture row: no pointer to the query outlives load.)
struct Scatter {
  features::HistScatter hist;
  std::vector<float> texture;
};
thread_local Scatter tls;
}  // namespace

PackedRows PackedRows::of(const features::FeatureSet& db, const std::vector<int64_t>& rows) {
  PackedRows p;
  const int T = db.texture_dims;
  p.texture_dims = T;
  p.row = rows;
  p.begin.reserve(rows.size() + 1);
  p.sq.reserve(rows.size());
  p.texture.assign(rows.size() * T, 0.0f);
  for (size_t i = 0; i < rows.size(); ++i) {
    int64_t sq = 0;
    if (rows[i] >= 0) {
      const size_t r = static_cast<size_t>(rows[i]);
      for (int64_t k = db.hist_indptr[r]; k < db.hist_indptr[r + 1]; ++k) {
        p.bins.push_back(db.hist_indices[k]);
        p.counts.push_back(db.hist_counts[k]);
      }
      sq = features::hist_sq_norm(db, r);
      std::copy(db.texture_row(r), db.texture_row(r) + T, p.texture.begin() + i * T);
    }
    p.sq.push_back(sq);
    p.begin.push_back(static_cast<int64_t>(p.bins.size()));
  }
  return p;
}

QueryDistance::QueryDistance(const features::FeatureSet& db) : db_(db), sq_norm_(db.rows(), 0) {
  for (size_t r = 0; r < db.rows(); ++r) sq_norm_[r] = features::hist_sq_norm(db, r);
}

void QueryDistance::check_layout(const features::FeatureSet& q) const {
  util::require(q.hist_bins == db_.hist_bins && q.texture_dims == db_.texture_dims &&
                    q.window_pixels == db_.window_pixels,
                "query features", "layout (bins " + std::to_string(q.hist_bins) + ", T " + std::to_string(q.texture_dims) +
                                      ", N*N " + std::to_string(q.window_pixels) + ") differs from the database's");
}

void QueryDistance::load(const features::FeatureSet& q, size_t row) const {
  Scatter& s = tls;
  s.hist.load(q, row);
  s.texture.assign(q.texture_row(row), q.texture_row(row) + q.texture_dims);
}

double QueryDistance::operator()(size_t r) const {
  const Scatter& s = tls;
  return features::hist_term(s.hist.sq_diff(db_, r, sq_norm_[r]), db_.window_pixels) +
         texture_l1(s.texture.data(), db_.texture_row(r), db_.texture_dims);
}

double QueryDistance::operator()(const PackedRows& p, size_t i) const {
  const Scatter& s = tls;
  const int64_t b = p.begin[i];
  return features::hist_term(s.hist.sq_diff(p.bins.data() + b, p.counts.data() + b, p.begin[i + 1] - b, p.sq[i]),
                             db_.window_pixels) +
         texture_l1(s.texture.data(), p.texture.data() + i * p.texture_dims, p.texture_dims);
}

BruteForce::BruteForce(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels)
    : db_(std::move(db)), labels_(std::move(labels)), dist_(*db_) {
  util::require(labels_.size() == db_->rows(), "BruteForce: labels", "length differs from the database rows");
}

Neighbour BruteForce::search(const features::FeatureSet& q, size_t row) const {
  dist_.load(q, row);
  Neighbour best;
  for (size_t r = 0; r < db_->rows(); ++r) {
    const double d = dist_(r);
    if (d < best.distance) {
      best.distance = d;
      best.index = static_cast<int64_t>(r);
    }
  }
  best.distance_computations = static_cast<uint32_t>(db_->rows());
  if (best.index >= 0) best.label = labels_[best.index];
  return best;
}

}  // namespace wmscene::index
