#include "pipeline/perceiver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "util/error.hpp"
#include "util/timer.hpp"

namespace wmscene::pipeline {

void PerceiveOptions::Check() const {
  features::DeviceSpec::parse(device);
  blobs.Check();
  util::require(threads >= 1 && threads <= 256, "--threads", "must be in 1..256");
  util::require(max_chunks >= 0 && max_chunks <= 100000, "--max-chunks", "must be in 0..100000 (0: every chunk)");
}

namespace {

// f(unit, thread) over units 0..n-1: thread t of T takes every T-th unit from t, with T at most
// threads and at least per_thread units a thread.
template <class F>
void parallel_units(size_t n, int threads, size_t per_thread, const F& f) {
  const int T = static_cast<int>(std::min<size_t>(static_cast<size_t>(threads), std::max<size_t>(1, n / per_thread)));
  auto work = [&](int t) {
    for (size_t q = static_cast<size_t>(t); q < n; q += static_cast<size_t>(T)) f(q, t);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < T; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
}

}  // namespace

Perceiver::Perceiver(const model::Model& model, const PerceiveOptions& options)
    : model_(model),
      options_(options),
      extractor_((options.Check(), model.params), features::DeviceSpec::parse(options.device)) {
  if (model.params.keypoint_units()) bits_ = features::BitsTable(*model.keypoint_rows, true);
  else tree_.emplace(model.search_tree());
  idf_ = model.idf_weights();
  offered_.assign(model.percepts.size() + 1, 0);
  for (size_t l = 1; l < offered_.size(); ++l) offered_[l] = model.offered(static_cast<int>(l));
  all_offered_ = std::find(offered_.begin() + 1, offered_.end(), 0) == offered_.end();
}

Perception Perceiver::perceive(const cv::Mat& frame, const std::string& what) {
  util::Stopwatch clock;
  const features::FrameFeatures f = extractor_.extract(frame, what);
  const double features_ms = clock.ms();
  Perception p = perceive_features(f, what);
  p.features_ms = features_ms;
  return p;
}

Perception Perceiver::perceive_features(const features::FrameFeatures& f, const std::string& what) const {
  if (!(f.params == model_.params))
    throw util::InputError(what + ": features computed with " + f.params.describe() + ", the model needs " +
                           model_.params.describe());
  Perception p;
  util::Stopwatch clock;
  if (model_.params.keypoint_units()) {
    label_keypoints(f, p);
    p.labels_ms = clock.ms();
    clock.restart();
    keypoint_chunks(p);
    p.blobs_ms = clock.ms();
    return p;
  }
  p.grid = f.grid;
  p.labels.cols = f.grid.cols;
  p.labels.rows = f.grid.rows;
  const size_t n = f.set.rows();
  p.labels.labels.assign(n, 0);
  p.nearest.assign(n, -1);
  // Segment pooling: the windows of a segment share one row, so one search per segment.
  const bool pooled = f.params.segments != "none" && f.params.segment.pool == "segment";
  features::RowGroups groups;
  if (pooled) groups = features::group_equal_rows(f.set);
  const size_t queries = pooled ? groups.first.size() : n;
  std::vector<uint64_t> dist(static_cast<size_t>(options_.threads), 0);
  const double gate = model_.assignment.gate_distance;
  parallel_units(queries, options_.threads, 256, [&](size_t q, int t) {
    const size_t r = pooled ? groups.first[q] : q;
    const index::Neighbour nb = tree_->search(f.set, r, model_.tree_options.checks, gate);
    p.labels.labels[r] = model_.assignment.takes(nb.label, nb.distance) ? nb.label : 0;
    p.nearest[r] = nb.index;
    dist[static_cast<size_t>(t)] += nb.distance_computations;
  });
  for (auto d : dist) p.distance_computations += d;
  if (pooled)
    for (size_t r = 0; r < n; ++r) {
      const size_t first = groups.first[groups.of[r]];
      p.labels.labels[r] = p.labels.labels[first];
      p.nearest[r] = p.nearest[first];
    }
  p.labels_ms = clock.ms();
  clock.restart();
  if (all_offered_) {
    p.chunks = scene::find_chunks(p.labels, options_.blobs, &p.blob_ids);
  } else {  // percepts above max_df label windows but give no chunk
    scene::LabelGrid chunked = p.labels;
    for (auto& l : chunked.labels) l = offered_[static_cast<size_t>(l)] ? l : 0;
    p.chunks = scene::find_chunks(chunked, options_.blobs, &p.blob_ids);
  }
  if (options_.max_chunks > 0) {
    std::vector<double> score;
    for (const auto& c : p.chunks) score.push_back(double(c.area) * idf_[static_cast<size_t>(c.percept) - 1]);
    scene::keep_top_chunks(p.chunks, score, options_.max_chunks, &p.blob_ids);
  }
  p.blobs_ms = clock.ms();
  return p;
}

void Perceiver::label_keypoints(const features::FrameFeatures& f, Perception& p) const {
  const std::vector<features::OrbBits> q = features::pack_bits(f.set, "keypoints");
  const size_t n = q.size();
  if (f.points.size() != 2 * n) throw util::InputError("keypoints: " + std::to_string(f.points.size()) + " coordinates for " + std::to_string(n) + " keypoints");
  p.grid = f.grid;
  p.points = f.points;
  p.labels.cols = static_cast<int>(n);
  p.labels.rows = n > 0 ? 1 : 0;
  p.labels.labels.assign(n, 0);
  p.nearest.assign(n, -1);
  const model::Assignment& a = model_.assignment;
  const bool ratio = a.match_ratio > 0.0;
  parallel_units(n, options_.threads, 64, [&](size_t k, int) {
    // With the ratio test, the same scan also finds the nearest row of another label.
    features::BitsMatch nb;
    if (ratio) {
      nb = bits_.match(q[k], model_.labels);
    } else {
      const features::BitsNeighbour b = bits_.nearest(q[k]);
      nb.index = b.index, nb.hamming = b.hamming;
    }
    if (nb.index < 0) return;
    const int label = model_.labels[static_cast<size_t>(nb.index)];
    p.nearest[k] = nb.index;
    if (a.takes(label, features::bits_distance(nb.hamming)) && a.distinct_match(nb.hamming, nb.other))
      p.labels.labels[k] = label;
  });
  p.distance_computations = uint64_t(n) * bits_.size();
}

void Perceiver::keypoint_chunks(Perception& p) const {
  const size_t n = p.labels.labels.size();
  p.blob_ids.assign(n, -1);
  std::vector<int32_t> chunk_of(model_.percepts.size() + 1, -1);
  for (size_t k = 0; k < n; ++k) {  // one chunk per offered percept present, in percept order
    const int l = p.labels.labels[k];
    if (l > 0 && offered_[static_cast<size_t>(l)]) chunk_of[static_cast<size_t>(l)] = 0;
  }
  for (size_t l = 1; l < chunk_of.size(); ++l)
    if (chunk_of[l] == 0) {
      chunk_of[l] = static_cast<int32_t>(p.chunks.size());
      scene::Chunk c;
      c.percept = static_cast<int32_t>(l);
      c.blob = chunk_of[l];
      c.col0 = c.row0 = std::numeric_limits<int>::max();
      c.col1 = c.row1 = std::numeric_limits<int>::min();
      p.chunks.push_back(c);
    }
  for (size_t k = 0; k < n; ++k) {
    const int l = p.labels.labels[k];
    if (l <= 0 || chunk_of[static_cast<size_t>(l)] < 0) continue;
    const int32_t i = chunk_of[static_cast<size_t>(l)];
    scene::Chunk& c = p.chunks[static_cast<size_t>(i)];
    const int x = static_cast<int>(p.points[2 * k]), y = static_cast<int>(p.points[2 * k + 1]);
    ++c.area;
    c.col0 = std::min(c.col0, x), c.col1 = std::max(c.col1, x);
    c.row0 = std::min(c.row0, y), c.row1 = std::max(c.row1, y);
    c.centroid_col += p.points[2 * k], c.centroid_row += p.points[2 * k + 1];
    p.blob_ids[k] = i;
  }
  for (auto& c : p.chunks) c.centroid_col /= c.area, c.centroid_row /= c.area;
  if (options_.max_chunks > 0) {
    std::vector<double> score;
    for (const auto& c : p.chunks) score.push_back(double(c.area) * idf_[static_cast<size_t>(c.percept) - 1]);
    scene::keep_top_chunks(p.chunks, score, options_.max_chunks, &p.blob_ids);
  }
}

std::vector<std::string> Perceiver::chunk_percepts(const Perception& p) const {
  std::vector<std::string> out;
  out.reserve(p.chunks.size());
  for (const auto& c : p.chunks) out.push_back(model_.percept_name(c.percept));
  return out;
}

std::vector<double> Perceiver::chunk_areas(const Perception& p) {
  std::vector<double> out;
  out.reserve(p.chunks.size());
  const double n = double(std::max<size_t>(1, p.labels.labels.size()));
  for (const auto& c : p.chunks) out.push_back(double(c.area) / n);
  return out;
}

}  // namespace wmscene::pipeline
