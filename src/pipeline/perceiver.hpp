// From a frame to chunks with a model: features -> window labels through the model's search
// tree -> blobs -> chunks. Shared by the runtime and by the classifier training of build-model.
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "features/extract.hpp"
#include "features/keypoints.hpp"
#include "index/search_tree.hpp"
#include "model/model.hpp"
#include "scene/blobs.hpp"

namespace wmscene::pipeline {

// The classifiers' chunks by default (build-model, evaluate, the runtime of a model without
// classifiers): the paper's blobs, only the kDefaultMaxChunks of largest area x idf offered
// (--max-chunks). Measured better for the WM on held-out real frames and on the simulator's
// second passes (docs/results/percepts.md, tenth round). The paper's chunk sets: --max-chunks 0.
constexpr int kDefaultMaxChunks = 3;

struct PerceiveOptions {
  std::string device = "auto";  // --device auto|opencl|opencl:N|scalar
  scene::BlobOptions blobs;     // connectivity, minimum blob size, blobs or percepts
  // > 0: only the max_chunks chunks of largest area x idf (the model's idf of their percept)
  // are offered: the frame's most distinctive percepts, a chunk set of the paper's size.
  int max_chunks = kDefaultMaxChunks;
  int threads = 2;              // threads for the window searches
  void Check() const;
};

// The units are the windows of the grid, or for a keypoint model (FeatureParams::units orb) the
// frame's keypoints: then labels is one row of them, grid is the frame's pixel grid (chunk boxes
// and centroids in pixels) and points holds their positions.
struct Perception {
  features::WindowGrid grid;
  // Per unit: 0 unassigned (nearest row unassigned, or farther than the model's gate or the
  // percept's reach), 1..P.
  scene::LabelGrid labels;
  std::vector<int32_t> blob_ids;      // per unit: chunk index or -1
  std::vector<int64_t> nearest;       // per unit: the database row the search found (-1: none)
  std::vector<float> points;          // keypoint units: x, y of each unit (pixels); else empty
  std::vector<scene::Chunk> chunks;
  uint64_t distance_computations = 0;
  double features_ms = 0, labels_ms = 0, blobs_ms = 0;
};

class Perceiver {
 public:
  // The model must outlive the perceiver.
  Perceiver(const model::Model& model, const PerceiveOptions& options);
  Perception perceive(const cv::Mat& frame, const std::string& what);
  // The same from features already extracted with the model's parameters (features_ms 0).
  // InputError when their parameters differ from the model's.
  Perception perceive_features(const features::FrameFeatures& f, const std::string& what) const;
  // The percept names of the chunks (one per blob), for the voting task.
  std::vector<std::string> chunk_percepts(const Perception& p) const;
  // Per chunk: its units' share of the frame's units (wm::VotingImage::areas).
  static std::vector<double> chunk_areas(const Perception& p);
  const features::Extractor& extractor() const { return extractor_; }
  // The model's idf per percept (Model::idf_weights, computed once here).
  const std::vector<double>& idf() const { return idf_; }

 private:
  // Keypoint units: exact nearest descriptors; chunks one per percept present.
  void label_keypoints(const features::FrameFeatures& f, Perception& p) const;
  void keypoint_chunks(Perception& p) const;

  const model::Model& model_;
  PerceiveOptions options_;
  features::Extractor extractor_;
  std::optional<index::SearchTree> tree_;  // window models
  features::BitsTable bits_;               // keypoint models: the database rows' bits
  std::vector<char> offered_;  // per label 0..P: gives chunks (0 never)
  bool all_offered_ = true;    // every percept gives chunks (no max_df filter to apply)
  std::vector<double> idf_;    // per percept: the model's idf (max_chunks ranking)
};

}  // namespace wmscene::pipeline
