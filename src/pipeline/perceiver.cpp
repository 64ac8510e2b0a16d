#include "pipeline/perceiver.hpp"

#include <algorithm>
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

Perceiver::Perceiver(const model::Model& model, const PerceiveOptions& options)
    : model_(model),
      options_(options),
      extractor_((options.Check(), model.params), features::DeviceSpec::parse(options.device)),
      tree_(model.search_tree()) {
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
  const int threads = static_cast<int>(std::min<size_t>(static_cast<size_t>(options_.threads), std::max<size_t>(1, queries / 256)));
  std::vector<uint64_t> dist(static_cast<size_t>(threads), 0);
  const double gate = model_.assignment.gate_distance;
  auto work = [&](int t) {
    for (size_t q = static_cast<size_t>(t); q < queries; q += static_cast<size_t>(threads)) {
      const size_t r = pooled ? groups.first[q] : q;
      const index::Neighbour nb = tree_.search(f.set, r, model_.tree_options.checks, gate);
      p.labels.labels[r] = nb.distance <= gate ? nb.label : 0;
      p.nearest[r] = nb.index;
      dist[static_cast<size_t>(t)] += nb.distance_computations;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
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
