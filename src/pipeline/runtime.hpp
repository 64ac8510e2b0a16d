// The runtime a robot controller links: load a model, then process(frame) -> result
// (DESIGN.md pipeline: features -> labels -> blobs -> chunks -> working-memory vote).
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "model/model.hpp"
#include "pipeline/perceiver.hpp"
#include "wm/voting.hpp"

namespace wmscene::pipeline {

struct RuntimeOptions {
  PerceiveOptions perceive;
  int wm_size = 0;          // 0: the model's trained WM; other: a fresh WM of that size
  double epsilon = -1;      // < 0: the model's; else exploration probability while voting
  bool learn = false;       // keep learning from the reward of labelled frames (TD)
  double alpha = 0.1;       // learning rate of a fresh WM
  uint64_t seed = 1;
  // true: perceive's chunk settings (connectivity, min_blob_size, merge_percepts, max_chunks)
  // are taken from the model (model::ChunkSettings: how its classifiers were trained; a model
  // without classifiers has none, and perceive's own are used); false: perceive's own.
  bool chunks_from_model = true;
  void Check() const;
};

struct FrameResult {
  size_t index = 0;
  std::string source;
  Perception perception;
  std::vector<std::string> chunk_percepts;  // per chunk
  wm::Vote vote;
  bool decision = false;                    // target?
  std::optional<bool> label;                // ground truth when labels were given
  std::optional<bool> perceptron, svm;      // the baselines' decisions, when the model has them
  double vote_ms = 0, total_ms = 0;
};

class Runtime {
 public:
  Runtime(model::Model model, const RuntimeOptions& options);
  // One frame; label (optional) is the frame's truth: with learn, its reward trains the WM.
  FrameResult process(const cv::Mat& frame, const std::string& source = "frame",
                      std::optional<bool> label = std::nullopt);
  // The truth of the last processed frame (one processed without a label): with learn, its
  // reward trains the WM (applied at the next frame or finish()). InputError before the
  // first frame or when the runtime does not learn.
  void feedback(bool label);
  // Applies the last pending reward (call before saving the model).
  void finish();
  // The model with the current WM (for --save-model).
  const model::Model& model();
  nlohmann::json to_json(const FrameResult& r) const;
  // The frame with window labels in percept colours, blob outlines, the chunks in the WM
  // highlighted and the decision written on it.
  cv::Mat overlay(const cv::Mat& frame, const FrameResult& r) const;
  const std::string& device_name() const { return device_; }

 private:
  model::Model model_;
  RuntimeOptions options_;
  std::unique_ptr<Perceiver> perceiver_;
  wm::Voter* voter_ = nullptr;
  std::vector<std::string> percept_names_;  // model_.percept_names(), the baselines' vocabulary
  std::string device_;
  size_t frames_ = 0;
};

// Summary of a run: frames, decisions, accuracy (when labelled), latency median and p95.
struct RunSummary {
  size_t frames = 0, targets = 0, labelled = 0, correct = 0, skipped = 0;
  std::vector<double> latency_ms;
  std::vector<double> features_ms, labels_ms, blobs_ms, vote_ms;  // per-stage, per frame
  bool interrupted = false;
  void add(const FrameResult& r);
  nlohmann::json to_json() const;
  std::string text() const;
};

}  // namespace wmscene::pipeline
