#include "pipeline/runtime.hpp"

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "baselines/baselines.hpp"
#include "pipeline/builder.hpp"
#include "util/error.hpp"
#include "util/plot.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"

namespace wmscene::pipeline {

void RuntimeOptions::Check() const {
  perceive.Check();
  util::require(wm_size >= 0 && wm_size <= 6, "--wm-size", "must be in 1..6 (0 = the model's)");
  util::require(epsilon < 0 || epsilon <= 1, "--epsilon", "must be a probability in [0, 1]");
  util::require(alpha > 0 && alpha <= 10, "--alpha", "must be in (0, 10]");
}

Runtime::Runtime(model::Model model, const RuntimeOptions& options) : model_(std::move(model)), options_(options) {
  options_.Check();
  // A model without classifiers records no chunk settings (its ChunkSettings are the paper's
  // blobs of an older file): perceive's own then, the defaults build-model would train with.
  if (options_.chunks_from_model && model_.has_classifiers()) {
    const model::ChunkSettings& c = model_.chunks;
    options_.perceive.blobs.connectivity = c.connectivity;
    options_.perceive.blobs.min_blob_size = c.min_blob_size;
    options_.perceive.blobs.merge_percepts = c.merge_percepts;
    options_.perceive.max_chunks = c.max_chunks;
  }
  perceiver_ = std::make_unique<Perceiver>(model_, options_.perceive);
  device_ = perceiver_->extractor().device_name();
  const bool fresh = !model_.voter || (options_.wm_size > 0 && model_.voter->wm().options().capacity != options_.wm_size);
  if (fresh) {
    wm::Options o;
    o.capacity = options_.wm_size > 0 ? options_.wm_size : 2;
    o.alpha = options_.alpha;
    o.seed = options_.seed;
    if (model_.voter)
      util::log().warn("--wm-size {}: the model's working memory has size {}; starting an untrained one",
                       o.capacity, model_.voter->wm().options().capacity);
    else if (!options_.learn)
      util::log().warn("the model has no trained working memory; votes come from an untrained one (use --learn with --labels, or build-model --labels)");
    model_.voter.emplace(model_.percept_names(), o);
  }
  voter_ = &*model_.voter;
  percept_names_ = model_.percept_names();
  voter_->set_term_idf(model_.idf_weights(voter_->percepts()));  // the joint rule's term weights
  if (options_.epsilon >= 0) voter_->wm().set_epsilon(options_.epsilon);
  voter_->set_learning(options_.learn);
}

FrameResult Runtime::process(const cv::Mat& frame, const std::string& source, std::optional<bool> label) {
  util::Stopwatch total;
  FrameResult r;
  r.index = frames_++;
  r.source = source;
  r.label = label;
  r.perception = perceiver_->perceive(frame, source);
  r.chunk_percepts = perceiver_->chunk_percepts(r.perception);
  const std::vector<double> areas = Perceiver::chunk_areas(r.perception);  // the WM's levels, the baselines' code
  util::Stopwatch vote;
  r.vote = voter_->vote(r.chunk_percepts, areas);
  r.decision = r.vote.target;
  if (options_.learn && label) voter_->feedback(*label);
  if (model_.perceptron || model_.svm) {
    const wm::VotingImage image{r.chunk_percepts, false, areas};
    const auto x = baselines::input_vector(image, percept_names_, model_.baseline_input, perceiver_->idf());
    if (model_.perceptron) r.perceptron = model_.perceptron->predict(x);
    if (model_.svm) r.svm = model_.svm->predict(x);
  }
  r.vote_ms = vote.ms();
  r.total_ms = total.ms();
  return r;
}

void Runtime::feedback(bool label) {
  if (!options_.learn) throw util::InputError("feedback: the runtime does not learn (RuntimeOptions::learn is off)");
  if (frames_ == 0) throw util::InputError("feedback: no frame processed yet");
  voter_->feedback(label);
}

void Runtime::finish() {
  if (options_.learn) voter_->flush();
}

const model::Model& Runtime::model() {
  finish();
  return model_;
}

nlohmann::json Runtime::to_json(const FrameResult& r) const {
  nlohmann::json chunks = nlohmann::json::array();
  const auto& g = r.perception.grid;
  const bool keypoints = model_.params.keypoint_units();  // boxes and centroids of keypoints, in pixels
  for (size_t i = 0; i < r.perception.chunks.size(); ++i) {
    const auto& c = r.perception.chunks[i];
    const int x0 = c.col0 * g.shift, y0 = c.row0 * g.shift;
    const int x1 = c.col1 * g.shift + g.window, y1 = c.row1 * g.shift + g.window;
    chunks.push_back({{"percept", r.chunk_percepts[i]}, {"percept_id", c.percept}, {"area", c.area},
                      {"bbox", {x0, y0, x1 - x0, y1 - y0}},
                      {"centroid", keypoints ? nlohmann::json{c.centroid_col, c.centroid_row}
                                             : nlohmann::json{c.centroid_col * g.shift + g.window / 2.0,
                                                              c.centroid_row * g.shift + g.window / 2.0}}});
  }
  nlohmann::json wm_contents = nlohmann::json::array();
  for (size_t i = 0; i < r.vote.selected.size(); ++i)
    wm_contents.push_back({{"chunk", r.vote.selected[i]}, {"blob", r.vote.selected_blobs[i]}});
  nlohmann::json j = {
      {"frame", r.index}, {"source", r.source}, {"decision", r.decision ? "target" : "non-target"},
      {"votes", {{"target", r.vote.landmark}, {"non_target", r.vote.non_landmark}, {"value", r.vote.value}}},
      {"chunks", chunks}, {"wm", wm_contents},
      {"ms", {{"features", r.perception.features_ms}, {"labels", r.perception.labels_ms},
              {"blobs", r.perception.blobs_ms}, {"vote", r.vote_ms}, {"total", r.total_ms}}},
      {"distance_computations", r.perception.distance_computations}};
  if (r.vote.summed) {  // the summed vote decided
    j["votes"]["margin"] = r.vote.margin;
    if (r.vote.lead_blob >= 0)
      j["votes"]["lead"] = {{"blob", r.vote.lead_blob},
                            {"percept", r.chunk_percepts[static_cast<size_t>(r.vote.lead_blob)]},
                            {"term", r.vote.lead_term}};
  }
  if (r.label) {
    j["label"] = *r.label ? "target" : "non-target";
    j["correct"] = *r.label == r.decision;
  }
  if (r.perceptron) j["perceptron"] = *r.perceptron ? "target" : "non-target";
  if (r.svm) j["svm"] = *r.svm ? "target" : "non-target";
  return j;
}

namespace {

// The decision written across the top of an overlay.
void decision_banner(cv::Mat& out, const FrameResult& r) {
  char votes[64];
  if (r.vote.summed)
    std::snprintf(votes, sizeof votes, "margin %+.3f", r.vote.margin);
  else
    std::snprintf(votes, sizeof votes, "%d L / %d NL", r.vote.landmark, r.vote.non_landmark);
  std::string text = std::string(r.decision ? "TARGET" : "non-target") + "  (" + votes + ")";
  if (r.label) text += *r.label == r.decision ? "  correct" : "  WRONG";
  const cv::Scalar colour = r.decision ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230);
  cv::rectangle(out, cv::Rect(0, 0, out.cols, 26), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(out, text, cv::Point(6, 19), cv::FONT_HERSHEY_SIMPLEX, 0.6, colour, 2);
}

void chunk_name(cv::Mat& out, const std::string& name, cv::Point at) {
  cv::putText(out, name, at, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 3);
  cv::putText(out, name, at, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 255, 255), 1);
}

}  // namespace

cv::Mat Runtime::overlay(const cv::Mat& frame, const FrameResult& r) const {
  const cv::Mat bgr = features::to_bgr8(frame, r.source);
  // Boxed: the chunks that decided. The WM's contents under the count rule; under a summed vote
  // its lead, the chunk whose term pushed hardest toward the decision (the contents do not
  // decide there).
  std::vector<bool> in_wm(r.perception.chunks.size(), false);
  std::vector<int64_t> boxed = r.vote.selected_blobs;
  if (r.vote.summed) boxed.assign(r.vote.lead_blob >= 0 ? 1 : 0, r.vote.lead_blob);
  for (int64_t b : boxed)
    if (b >= 0 && static_cast<size_t>(b) < in_wm.size()) in_wm[static_cast<size_t>(b)] = true;
  if (model_.params.keypoint_units()) {  // keypoints in percept colours; the deciding chunks boxed
    cv::Mat out = bgr * 0.6;
    draw_keypoint_labels(out, model_, r.perception.points, r.perception.labels.labels);
    for (size_t i = 0; i < r.perception.chunks.size(); ++i) {
      if (!in_wm[i]) continue;
      const auto& c = r.perception.chunks[i];
      cv::rectangle(out, cv::Rect(cv::Point(c.col0 - 6, c.row0 - 6), cv::Point(c.col1 + 6, c.row1 + 6)),
                    cv::Scalar(0, 255, 255), 2);
      chunk_name(out, r.chunk_percepts[i], cv::Point(std::max(0, c.col0 - 6), std::max(40, c.row0 - 10)));
    }
    decision_banner(out, r);
    return out;
  }
  const auto& g = r.perception.grid;
  cv::Mat paint = bgr.clone();
  for (int w = 0; w < g.count(); ++w) {
    const int l = r.perception.labels.labels[static_cast<size_t>(w)];
    if (l == 0) continue;
    model_.percept_name(l);  // range check
    const int x0 = g.x(w) + (g.window - g.shift) / 2, y0 = g.y(w) + (g.window - g.shift) / 2;
    cv::rectangle(paint, cv::Rect(x0, y0, g.shift, g.shift), plot::label_colour(l), cv::FILLED);
  }
  cv::Mat out;
  cv::addWeighted(bgr, 0.45, paint, 0.55, 0, out);
  for (size_t i = 0; i < r.perception.chunks.size(); ++i) {
    const auto& c = r.perception.chunks[i];
    cv::Mat mask(g.rows, g.cols, CV_8U, cv::Scalar(0));
    for (int w = 0; w < g.count(); ++w)
      if (r.perception.blob_ids[static_cast<size_t>(w)] == static_cast<int32_t>(i)) mask.at<uint8_t>(w / g.cols, w % g.cols) = 255;
    cv::Mat big;
    cv::resize(mask, big, cv::Size(g.cols * g.shift, g.rows * g.shift), 0, 0, cv::INTER_NEAREST);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(big, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    const cv::Point off((g.window - g.shift) / 2, (g.window - g.shift) / 2);
    for (auto& ct : contours)
      for (auto& p : ct) p += off;
    cv::drawContours(out, contours, -1, in_wm[i] ? cv::Scalar(0, 255, 255) : cv::Scalar(255, 255, 255), in_wm[i] ? 3 : 1);
    if (in_wm[i]) {
      const cv::Point at(c.col0 * g.shift + off.x, std::max(12, c.row0 * g.shift + off.y - 4));
      chunk_name(out, r.chunk_percepts[i], at);
    }
  }
  decision_banner(out, r);
  return out;
}

void RunSummary::add(const FrameResult& r) {
  ++frames;
  targets += r.decision;
  latency_ms.push_back(r.total_ms);
  features_ms.push_back(r.perception.features_ms);
  labels_ms.push_back(r.perception.labels_ms);
  blobs_ms.push_back(r.perception.blobs_ms);
  vote_ms.push_back(r.vote_ms);
  if (r.label) {
    ++labelled;
    correct += *r.label == r.decision;
  }
}

nlohmann::json RunSummary::to_json() const {
  nlohmann::json j = {{"summary", true}, {"frames", frames}, {"target_decisions", targets},
                      {"non_target_decisions", frames - targets}, {"skipped", skipped},
                      {"latency_ms", {{"median", util::median(latency_ms)}, {"p95", util::quantile(latency_ms, 0.95)}}},
                      {"stage_median_ms", {{"features", util::median(features_ms)}, {"labels", util::median(labels_ms)},
                                           {"blobs", util::median(blobs_ms)}, {"vote", util::median(vote_ms)}}},
                      {"frames_per_second", latency_ms.empty() ? 0.0 : 1000.0 / util::median(latency_ms)},
                      {"interrupted", interrupted}};
  if (labelled) j["accuracy"] = double(correct) / labelled, j["labelled"] = labelled;
  return j;
}

std::string RunSummary::text() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "frames %zu: %zu target, %zu non-target%s; latency median %.1f ms, p95 %.1f ms (features %.1f, labels %.1f, "
                "blobs %.2f, vote %.3f)",
                frames, targets, frames - targets, skipped ? (", " + std::to_string(skipped) + " skipped").c_str() : "",
                util::median(latency_ms), util::quantile(latency_ms, 0.95), util::median(features_ms),
                util::median(labels_ms), util::median(blobs_ms), util::median(vote_ms));
  std::string s = buf;
  if (labelled) {
    std::snprintf(buf, sizeof buf, "; accuracy %.1f%% (%zu of %zu labelled)", 100.0 * correct / labelled, correct, labelled);
    s += buf;
  }
  if (interrupted) s += " (interrupted)";
  return s;
}

}  // namespace wmscene::pipeline
