// Place recognition scored on frames the model has not seen (the `evaluate` command): the
// project's classifiers (working memory for several capacities, perceptron, linear SVM), frozen
// after the paper's training protocol and, on a second pass, also learning online from the test
// labels; beside them, in the same run on the same split, the retrieval peers of eval/peers.hpp.
//
// Protocols:
//  * two passes: percepts learned from the training pass's images, classifiers and peers trained
//    on its labelled frames, every labelled frame of the test pass scored;
//  * leave-one-out over one labelled set: each scored frame is held out in turn; its fold learns
//    its own percepts (MST and cut) from the other frames, the features being extracted once for
//    all folds (`percepts_all`: one unsupervised model from every frame, said in the report).
// Label CSVs are build-model's (`file` + 0/1 columns) with an optional 0/1 `margin` column: a
// frame with margin 1 (on a place's edge) is neither scored nor used to train a classifier or
// a peer; it still takes part in the unsupervised percept learning.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "eval/masks.hpp"
#include "eval/peers.hpp"
#include "eval/scoring.hpp"
#include "pipeline/builder.hpp"

namespace wmscene::eval {

struct EvaluateOptions {
  // Two passes.
  std::string train;         // DIR|CSV: the images the percepts are learned from
  std::string train_labels;  // label CSV of the training pass (classifiers and peers)
  std::string test;          // DIR|CSV: the test pass
  std::string test_labels;   // label CSV of the test pass (every row with margin 0 is scored)
  // Leave-one-out.
  bool leave_one_out = false;
  std::string images;        // DIR|CSV: the images of the percepts (default: the label CSV's files)
  std::string labels;        // label CSV
  bool percepts_all = false; // one unsupervised model from every frame instead of one per fold
  int folds = 0;             // 0: one fold per scored frame; K: K interleaved folds (frame i in fold i % K)

  std::vector<std::string> targets;      // label columns, each evaluated on its own
  std::string model;                     // an existing model: its percepts for every frame
  pipeline::BuildOptions build;          // features, cut, tree, device, seed, threads (images / out unused)
  // Whether the caller set the smallest percept / --max-chunks itself: with a keypoint --model
  // the keypoint units' defaults (pipeline::apply_unit_defaults) fill in the others.
  bool min_size_given = false, max_chunks_given = false;
  pipeline::ClassifierOptions classifier;  // WM and training protocol (wm_size, labels ignored)
  std::vector<int> wm_sizes{1, 2, 3};    // WM capacities evaluated
  // false (the command line without --wm-sizes): with keypoint units (built, or of --model) the
  // capacities are {1} instead: their joint vote does not read what the memory holds.
  bool wm_sizes_given = true;
  int wm_seeds = 3;                      // WM initial-weight seeds per capacity (metrics: their mean)
  bool learn = false;                    // two passes: also learn online from the test labels
  // With learn, the perceptron's online step: balanced (alpha x 0.5 / the share of the frame's
  // class among the training images, so that the rarer class, a place, is not outweighed along
  // the test pass) or plain (alpha, the paper's eqs. 8-9). The paper's protocol of bench-paper
  // is unchanged (its draws are balanced).
  std::string online_perceptron = "balanced";
  std::vector<std::string> peers{"orb", "orb_bow", "hsv", "percepts_tfidf"};
  PeerOptions peer;
  // The percepts against make-hallway's masks (DIR/masks/<name>.png beside each scored frame;
  // eval/masks.hpp): "auto" measures them when every scored frame has its mask (a note says how
  // many lacked one when only some do), "on" requires every mask, "off" does not measure.
  std::string masks = "auto";

  // InputError naming the option.
  void Check() const;
};

// One classifier or peer on one target: the scores over the scored frames, and per frame its
// decision and score (for a WM with several seeds: the first seed's).
struct MethodResult {
  std::string name;                  // wm2, perceptron, svm, orb, ...
  Scores scores;                     // mean over WM seeds for the WM
  double balanced_accuracy_min = 0, balanced_accuracy_max = 0;  // over WM seeds
  int seeds = 1;
  std::vector<bool> decisions;       // per scored frame
  std::vector<double> values;        // per scored frame: the score behind the PR curve
  PrCurve curve;                     // of values
};

// The landmark percept of a target (issue 12's goal: a percept present in >= 75% of the
// target's frames and <= 20% of the others). Per split, the percept whose presence (at least
// one chunk of it in the frame) separates the split's training frames best (presence in the
// target frames minus presence in the others; ties: the first name); its presence is then
// counted on the split's test frames, over every split.
struct LandmarkPercept {
  std::vector<std::string> names;           // per split (models differ per fold: names are per model)
  double train_target = 0, train_other = 0;  // presence in the training frames, mean over splits
  size_t test_targets = 0, test_targets_with = 0, test_others = 0, test_others_with = 0;
  double test_target() const { return test_targets ? double(test_targets_with) / double(test_targets) : 0.0; }
  double test_other() const { return test_others ? double(test_others_with) / double(test_others) : 0.0; }
  bool meets_goal() const { return test_targets > 0 && test_target() >= 0.75 && test_other() <= 0.2; }
};

// Picks the landmark percept of one split from its training images' chunks (percept names)
// and target flags: the name with the largest presence gap (ties: the first name); "" when no
// training image has a chunk. *target_rate / *other_rate get its training presence.
std::string landmark_percept(const std::vector<std::vector<std::string>>& chunks, const std::vector<bool>& target,
                             double* target_rate = nullptr, double* other_rate = nullptr);

struct TargetResult {
  std::string column;
  LandmarkPercept landmark;
  std::vector<bool> truth;               // per scored frame
  size_t train_targets = 0, train_others = 0;  // labelled training frames (two passes; per fold in LOO: all but one)
  std::vector<MethodResult> classifiers; // frozen
  std::vector<MethodResult> learned;     // online learning from the test labels (two passes with learn)
  std::vector<MethodResult> peers;
};

struct StageTime {
  std::string name;
  double seconds = 0;
};

struct EvaluationResult {
  std::string protocol;                  // "two-pass", "leave-one-out", "leave-one-out (percepts from all frames)"
  std::string settings;                  // feature parameters and cut, readable
  std::vector<std::string> scored_files; // per scored frame, in the order of the label CSV
  std::vector<std::string> margin_files; // frames not scored (margin 1)
  size_t percept_frames = 0;             // frames the (first) model's percepts were learned from
  size_t models = 0;                     // models built or loaded
  size_t percepts = 0;                   // percepts of the (first) model
  double percepts_mean = 0;              // mean over models
  double unassigned = 0;                 // share of the scored frames' windows left unassigned
  double chunks_median = 0, chunks_mean = 0;  // chunks a scored frame
  // Per scored frame, median milliseconds: features, window labels, blobs, and the WM vote per
  // capacity (wm_sizes order); ms_per_frame = features + labels + blobs + the largest WM's vote.
  double features_ms = 0, labels_ms = 0, blobs_ms = 0, ms_per_frame = 0;
  std::vector<double> vote_ms;
  std::vector<StageTime> stages;         // where the run's time went
  double seconds = 0;                    // the whole run
  std::vector<std::string> notes;        // what a reader must know (e.g. learn in LOO)
  std::vector<TargetResult> targets;
  // The scored frames' units against their masks (EvaluateOptions::masks); none when not measured.
  std::optional<MaskQuality> masks;

  // {"protocol", ..., "targets": {COL: {"classifiers": {NAME: {...}}, "learn": {...},
  //  "peers": {...}, "unassigned": .., "chunks_per_frame": ..}}}; undefined values as null.
  nlohmann::json to_json() const;
  // A readable table per target.
  std::string table() const;
};

// Runs the evaluation. InputError (exit 2) for bad options and input, before any long work
// where it can be known then: missing files, a target column missing from a label CSV, a test
// pass without a scored frame, a training set without a target or without a non-target frame.
EvaluationResult evaluate(const EvaluateOptions& options);

// DIR/report.md (tables, settings, timings; command is quoted at the top when given),
// DIR/pr-curves.png (per target: every classifier's and peer's precision-recall curve) and
// DIR/decisions.png (per target: the decisions along the scored frames beside the truth) and
// DIR/decisions.csv (decisions_csv). Written atomically file by file; DIR is created.
void write_report(const EvaluationResult& result, const std::string& dir, const std::string& command = "");
// Every decision of result as CSV, one row per target, scored frame and method (the first seed's
// for the WM, as decisions.png): target,frame,file,truth,group,method,decision,score, with
// frame the scored frame's index (0-based, scored_files' order), group classifier, learn or
// peer, truth and decision 0 / 1, and score the value behind the PR curve ("nan" when none).
// A field holding a comma, a quote or a line break is quoted (RFC 4180).
std::string decisions_csv(const EvaluationResult& result);

}  // namespace wmscene::eval
