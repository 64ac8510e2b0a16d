// EvaluateOptions::Check and evaluate(), which runs the steps of evaluate_internal.hpp in order:
// the frames and the splits, the features and peer descriptors once, per split the percepts,
// the perception, the landmark percept, the classifiers and the peers, then the results.
#include "eval/evaluate.hpp"

#include <algorithm>
#include <numeric>
#include <optional>
#include <set>

#include "eval/evaluate_internal.hpp"
#include "io/image.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/progress.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::eval {

using namespace detail;

void EvaluateOptions::Check() const {
  baselines::check_input(classifier.baseline_input, "--baseline-input");
  if (leave_one_out) {
    util::require(!labels.empty(), "--labels", "is required with --leave-one-out");
    util::require(folds == 0 || folds >= 2, "--folds", "must be 2 or more (0: one fold per frame)");
    util::require(train.empty() && train_labels.empty() && test.empty() && test_labels.empty(), "--leave-one-out",
                  "takes --images and --labels, not --train / --test");
  } else {
    util::require(!train_labels.empty(), "--train-labels", "is required (or --leave-one-out)");
    util::require(!test_labels.empty(), "--test-labels", "is required (or --leave-one-out)");
    util::require(images.empty() && labels.empty(), "--images / --labels", "belong to --leave-one-out");
    util::require(!percepts_all, "--percepts", "'all' belongs to --leave-one-out");
    util::require(folds == 0, "--folds", "belongs to --leave-one-out");
  }
  util::require(!targets.empty(), "--target", "is required: one or more label columns");
  std::set<std::string> seen;
  for (const auto& t : targets) {
    util::require(!t.empty(), "--target", "holds an empty column name");
    util::require(t != "margin" && t != "file", "--target", "'" + t + "' is not a place column");
    util::require(seen.insert(t).second, "--target", "names '" + t + "' twice");
  }
  util::require(!wm_sizes.empty(), "--wm-sizes", "must list one or more capacities");
  for (int w : wm_sizes) util::require(w >= 1 && w <= 6, "--wm-sizes", "each capacity must be in 1..6");
  util::require(wm_seeds >= 1 && wm_seeds <= 50, "--wm-seeds", "must be in 1..50");
  for (const auto& p : peers) {
    const auto& names = peer_names();
    util::require(std::find(names.begin(), names.end(), p) != names.end(), "--peers", "unknown peer '" + p + "'");
  }
  util::require(masks == "auto" || masks == "on" || masks == "off", "--masks", "must be auto, on or off");
  util::require(online_perceptron == "balanced" || online_perceptron == "plain", "--online-perceptron",
                "must be balanced or plain, not '" + online_perceptron + "'");
  peer.Check();
  build.params.Check();
  build.cluster.Check();
  build.tree.Check();
  build.CheckMst();
  build.CheckUnits();
  pipeline::ClassifierOptions c = classifier;
  c.labels_csv = "-";
  c.target_column = "-";
  c.wm_size = wm_sizes.front();
  c.Check();
  build.perceive.Check();
  features::DeviceSpec::parse(build.device);
}

namespace {

void check_stop() {
  if (util::stop_requested()) throw util::Error("interrupted; no result was written");
}

}  // namespace

EvaluationResult evaluate(const EvaluateOptions& given) {
  given.Check();
  EvaluateOptions o = given;  // the units' vote rule filled in below
  util::Stopwatch total, stage;
  EvaluationResult res;
  auto end_stage = [&](const std::string& name) {
    res.stages.push_back({name, stage.seconds()});
    util::log().info("evaluate: {} {:.1f} s", name, stage.seconds());
    stage.restart();
  };

  // ---- inputs, all checked before the long work ----
  std::optional<model::Model> loaded;
  if (!o.model.empty()) loaded.emplace(model::load_model(o.model));
  const features::FeatureParams params = loaded ? loaded->params : o.build.params;
  pipeline::apply_unit_vote_rule(o.classifier, params);
  if (!o.wm_sizes_given && params.keypoint_units()) o.wm_sizes = {1};
  const bool percepts_from_all = o.percepts_all || loaded.has_value();
  const Frames frames = read_frames(o, percepts_from_all, res);
  const std::vector<Split> splits = make_splits(o, frames, percepts_from_all);
  util::Stopwatch mask_clock;
  std::vector<std::string> mask_files = scored_masks(o, frames, res);
  const double mask_check_s = mask_clock.seconds();
  const std::vector<std::string>& files = frames.files;
  const std::vector<size_t>& percept_frames = frames.percept_frames;
  const size_t T = o.targets.size();

  // ---- features and peer descriptors, once ----
  check_stop();
  const pipeline::FeatureCorpus corpus =
      pipeline::extract_corpus(files, params, o.build.device, io::OnBadImage::Fail, false, o.build.features_cache);
  end_stage("features (" + std::to_string(files.size()) + " frames on " + corpus.device + ")");
  std::vector<std::string> pixel_peers;
  for (const auto& p : o.peers)
    if (p != "percepts_tfidf" && p != "window_nn") pixel_peers.push_back(p);
  std::map<size_t, FrameDescriptors> desc;  // corpus index -> descriptors (labelled frames)
  if (!pixel_peers.empty()) {
    std::set<size_t> need;
    for (const auto& l : frames.train) need.insert(l.corpus);
    for (const auto& l : frames.test) need.insert(l.corpus);
    util::Progress progress("peer descriptors", need.size());
    for (size_t c : need) {
      check_stop();
      desc[c] = describe_frame(features::to_bgr8(io::load_image(files[c]), files[c]), o.peer);
      progress.step();
    }
    progress.done();
    end_stage("peer descriptors");
  }

  const bool shared_model = loaded || o.percepts_all || !o.leave_one_out;
  const bool learn = o.learn && !o.leave_one_out;
  if (o.learn && o.leave_one_out)
    res.notes.push_back("--learn: in leave-one-out each fold tests one frame, whose decision is made before its label "
                        "arrives, so online learning gives the frozen decisions; it was not run.");
  if (loaded) res.notes.push_back("Percepts of the model " + o.model + " (learned from its own training images; the "
                                  "classifiers were trained anew per target).");
  else if (o.leave_one_out && o.percepts_all)
    res.notes.push_back("--percepts all: the percepts were learned once, without labels, from every frame (the held-out "
                        "frame included); only the classifiers and peers leave the frame out.");

  // ---- accumulators ----
  const size_t N = frames.test.size();
  Tally tally(o, N, learn);
  tally.mask_files = std::move(mask_files);
  double percept_s = 0, perceive_s = 0, classify_s = 0, peer_s = 0;
  std::vector<double> percept_counts;

  // ---- the splits ----
  std::optional<model::Model> shared;
  if (loaded) shared = std::move(loaded);
  // Folds: one exact MST over every percept frame, computed once; each fold's exact MST is
  // grown around its edges between the fold's rows (pipeline::learn_percepts with a base). The
  // approximate tree (--mst approx, or auto above its size) is no such base: each fold builds its own.
  std::optional<pipeline::CorpusMst> base;
  pipeline::BuildOptions bo = o.build;
  bo.params = params;
  if (!o.build.params.keypoint_units() && params.keypoint_units())  // a keypoint --model
    pipeline::apply_unit_defaults(bo, o.min_size_given, o.max_chunks_given);
  size_t percept_rows = 0;
  for (size_t i : percept_frames) percept_rows += corpus.frames[i].set.rows();
  if (!shared_model && o.build.core_k == 0 && !pipeline::uses_approx_mst(bo, percept_rows) &&
      !pipeline::pools_segments(params) && !params.keypoint_units() && o.build.percept_rows == "all") {
    util::Stopwatch clock;
    base = pipeline::corpus_mst(corpus, percept_frames, bo);
    percept_s += clock.seconds();
    res.notes.push_back("Each fold's exact MST was grown around the edges of the MST of all frames between the fold's "
                        "rows (they belong to the fold's MST by the cut property), which joins those pieces without a "
                        "scan.");
  }
  util::Progress progress(o.leave_one_out ? "folds" : "evaluate", splits.size());
  for (size_t si = 0; si < splits.size(); ++si) {
    check_stop();
    const Split& sp = splits[si];
    util::Stopwatch clock;
    std::optional<model::Model> fold_model;
    if (!shared || !shared_model) {
      model::Model m = pipeline::learn_percepts(corpus, sp.percept_frames, bo, nullptr, base ? &*base : nullptr);
      if (shared_model) shared = std::move(m);
      else fold_model = std::move(m);
    }
    const model::Model& m = fold_model ? *fold_model : *shared;
    if (si == 0) {
      res.percept_frames = m.provenance.files.size();
      res.percepts = m.percepts.size();
    }
    if (si == 0 || !shared_model) percept_counts.push_back(double(m.percepts.size()));
    percept_s += clock.seconds();
    clock.restart();

    // Perceive every frame the split needs.
    pipeline::PerceiveOptions po = bo.perceive;
    po.device = "scalar";  // the features are extracted already; no device is started per split
    po.threads = o.build.threads;
    pipeline::Perceiver perceiver(m, po);
    const PerceivedFrames seen =
        perceive_split(frames, corpus, m, perceiver, sp, tally, static_cast<uint32_t>(shared_model ? 0 : si));
    perceive_s += clock.seconds();
    clock.restart();

    // The landmark percept of each target in this split (chosen on its training frames), the
    // classifiers per target.
    add_landmarks(frames, sp, seen, tally);
    score_classifiers(o, learn, frames, sp, seen, m.percept_names(), perceiver.idf(), tally);
    classify_s += clock.seconds();
    clock.restart();

    // Peers: trained on the split's labelled training frames.
    score_peers(o, frames, sp, seen, desc, tally);
    peer_s += clock.seconds();
    progress.step();
  }
  progress.done();
  res.stages.push_back({"percepts: MST, cut, search tree (" + std::to_string(percept_counts.size()) + " models)", percept_s});
  res.stages.push_back({"window labels and chunks", perceive_s - tally.mask_seconds});
  if (!tally.mask_files.empty())
    res.stages.push_back({"percepts against the masks", mask_check_s + tally.mask_seconds});
  res.stages.push_back({"classifiers: training and decisions", classify_s});
  res.stages.push_back({"peers: training and retrieval", peer_s});
  res.models = percept_counts.size();
  res.percepts_mean = std::accumulate(percept_counts.begin(), percept_counts.end(), 0.0) / double(percept_counts.size());

  // ---- results ----
  res.unassigned = tally.windows ? double(tally.unassigned) / double(tally.windows) : 0.0;
  if (!tally.mask_files.empty()) {
    res.masks = mask_quality(tally.mask_units);
    if (res.masks->units != tally.windows || res.masks->unassigned != tally.unassigned)
      throw util::Error("evaluate: the masks counted " + std::to_string(res.masks->units) + " units, the frames " +
                        std::to_string(tally.windows));
  }
  res.chunks_median = util::median(tally.chunks_per_frame);
  res.chunks_mean = std::accumulate(tally.chunks_per_frame.begin(), tally.chunks_per_frame.end(), 0.0) / double(N);
  res.features_ms = util::median(tally.features_ms);
  res.labels_ms = util::median(tally.labels_ms);
  res.blobs_ms = util::median(tally.blobs_ms);
  for (const auto& v : tally.vote_ms) res.vote_ms.push_back(util::median(v));
  res.ms_per_frame = res.features_ms + res.labels_ms + res.blobs_ms + *std::max_element(res.vote_ms.begin(), res.vote_ms.end());
  EvaluateOptions used = o;  // the settings as applied (a keypoint --model's defaults included)
  used.build = bo;
  res.settings = describe_settings(used, params);
  for (size_t t = 0; t < T; ++t) {
    TargetResult tr;
    tr.column = o.targets[t];
    tr.landmark = tally.landmarks[t];
    if (!splits.empty()) {
      tr.landmark.train_target /= double(splits.size());
      tr.landmark.train_other /= double(splits.size());
    }
    for (const auto& l : frames.test) tr.truth.push_back(l.label[t]);
    for (const auto& l : frames.train) (l.label[t] ? tr.train_targets : tr.train_others)++;
    for (const auto& n : tally.classifier_names) {
      tr.classifiers.push_back(method_result(n, tally.frozen[t][n], tr.truth));
      if (learn) tr.learned.push_back(method_result(n, tally.online[t][n], tr.truth));
    }
    for (const auto& p : o.peers) tr.peers.push_back(method_result(p, tally.peers[t][p], tr.truth));
    res.targets.push_back(std::move(tr));
  }
  res.seconds = total.seconds();
  return res;
}

}  // namespace wmscene::eval
