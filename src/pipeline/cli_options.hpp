// Command-line options that shape a model (features, MST, cut, search tree, classifiers),
// declared once for build-model, evaluate and the benchmarks. Header-only: the executables
// link CLI11, the library does not.
#pragma once
#include <CLI/CLI.hpp>

#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include "features/cli_options.hpp"
#include "pipeline/builder.hpp"
#include "scene/blobs.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"

namespace wmscene::pipeline {

// --units' default is p.units as given (build-model and evaluate: kDefaultUnits; the features
// subcommand: the library's windows).
inline void add_feature_options(CLI::App& app, features::FeatureParams& p) {
  app.add_option("--units", p.units,
                 "what the percepts are learned from: windows (the paper's grid) or orb (ORB descriptors at keypoints; "
                 "docs/percepts.md \"Keypoint percepts\"); default " + p.units);
  app.add_option("--keypoints", p.keypoints, "--units orb: the most keypoints a frame (default 500)");
  app.add_option("--keypoint-side", p.keypoint_side,
                 "--units orb: a frame whose longer side is above this is shrunk to it before the detection (default " +
                     std::to_string(features::kDefaultKeypointSide) + "; 0: frames as they are)");
  app.add_option("--fast-threshold", p.fast_threshold,
                 "--units orb: FAST's corner threshold in grey levels, 1..255 (default " +
                     std::to_string(features::kDefaultFastThreshold) + ", cv::ORB's; lower finds corners in darker frames)");
  app.add_option("--orb-levels", p.orb_levels,
                 "--units orb: the levels of ORB's scale pyramid, 1..32 (default " + std::to_string(features::kDefaultOrbLevels) +
                     ", cv::ORB's)");
  app.add_option("--orb-scale", p.orb_scale,
                 "--units orb: the scale factor between the pyramid's levels, above 1 and at most 2 (default 1.2, cv::ORB's; "
                 "16 levels of 1.1: docs/results/percepts.md, twenty-fourth round)");
  app.add_option("--window", p.window, "window side N in pixels (Table 2: 15, 18, 21, 24)");
  app.add_option("--shift", p.shift, "window shift M in pixels (Table 2: 10, 12, 14, 16)");
  app.add_option("--gabor-set", p.gabor_set, "Gabor set 1, 2, 3 (paper Tables 3-5) or 0 for colour only");
  features::add_histogram_options(app, p);
}

// How blobs become chunks (--chunks blobs|percepts).
inline void add_chunk_options(CLI::App& app, scene::BlobOptions& b) {
  app.add_option_function<std::string>(
         "--chunks",
         [&b](const std::string& v) {
           util::require(v == "blobs" || v == "percepts", "--chunks", "must be blobs or percepts, not '" + v + "'");
           b.merge_percepts = v == "percepts";
         },
         "blobs: one chunk per blob (the paper, default); percepts: one chunk per percept present");
}

// The options that describe windows only: given with keypoint units, finish_percept_options
// refuses them rather than ignore them.
inline const char* const kWindowOnlyOptions[] = {"--window", "--shift", "--gabor-set", "--bins", "--achromatic",
                                                 "--colour-norm", "--segments", "--segment-k", "--segment-sigma",
                                                 "--segment-min", "--segment-scale", "--segment-pool", "--gradient",
                                                 "--gradient-cells", "--gradient-bins", "--gradient-patch",
                                                 "--gradient-weight", "--gradient-floor", "--features-cache",
                                                 "--core-k", "--percept-rows", "--epsilon-merge"};

// With keypoint units, InputError naming the first window-only option given (given(option):
// whether the caller was given it, "--units" included).
template <class Given>
void refuse_window_options(const features::FeatureParams& p, const Given& given) {
  if (!p.keypoint_units()) return;
  for (const char* opt : kWindowOnlyOptions)
    util::require(!given(std::string(opt)), opt,
                  std::string("describes windows, and the units are orb") + (given("--units") ? "" : " (the default)") +
                      "; add --units windows");
}

// Features, device, seed, threads, MST and cut, search tree. cut receives --cut (the caller
// sets o.cluster.rule from it: "longest-edges" when --clusters is given). --units defaults to
// kDefaultUnits.
inline void add_percept_options(CLI::App& app, BuildOptions& o, std::string& cut) {
  o.params.units = kDefaultUnits;
  app.add_option("--device", o.device, "auto|opencl|opencl:N|scalar");
  app.add_option("--features-cache", o.features_cache,
                 "folder of per-frame features: frames found there are not extracted again, the others are written "
                 "there (an interrupted run resumes; docs/performance.md)");
  app.add_option("--seed", o.seed, "seed of every random choice");
  app.add_option("--threads", o.threads, "threads for the MST and the searches");
  app.add_option("--cut", cut, "percepts from the MST: condensed (default) or longest-edges");
  app.add_option("--clusters", o.cluster.clusters, "longest-edges: number of percepts K (implies --cut longest-edges)");
  app.add_option("--min-cluster-size", o.cluster.min_cluster_size, "condensed: smallest percept, a fraction of the vectors");
  app.add_option("--min-cluster-rows", o.cluster.min_cluster_rows,
                 "condensed: smallest percept in vectors instead (default 0: --min-cluster-size; --units orb: 4)");
  app.add_option("--join", o.cluster.join, "condensed: nearest-core (default), gate or none");
  app.add_option("--unassigned", o.cluster.unassigned,
                 "gate: share of the training vectors left unassigned (the gate's distance leaves it)");
  app.add_option("--epsilon-merge", o.cluster.epsilon, "condensed: merge percepts born below this distance (0: off)");
  app.add_option("--max-df", o.max_df, "percepts in more than this share of the training frames give no chunk");
  app.add_option("--min-persistence", o.min_persistence,
                 "percepts whose frames have a neighbour training frame holding them in less than this share give no "
                 "chunk (0: off)");
  app.add_option("--match-ratio", o.match_ratio,
                 "--units orb: a keypoint takes its nearest descriptor's percept only when that one is nearer than "
                 "this x the nearest descriptor of another label (0: off; default 0.95 for keypoints)");
  app.add_option("--landmark-share", o.landmarks.min_share,
                 "--units orb: join percepts seen together, near each other, in at least this Jaccard share of their "
                 "training frames into one landmark percept (0: off, the default)");
  app.add_option("--landmark-radius", o.landmarks.radius,
                 "--landmark-share: near, as a share of the frame's diagonal (default 0.25)");
  app.add_option("--percept-rows", o.percept_rows,
                 "vectors the percepts are learned from: all (the paper) or distinct (those whose best matches lie "
                 "in few other training frames; the others unassigned)");
  app.add_option("--distinct-ratio", o.distinct.ratio,
                 "distinct: a frame matches a vector within this multiple of its nearest other-frame vector");
  app.add_option("--distinct-df", o.distinct.max_df,
                 "distinct: the largest share of the other training frames matching a distinctive vector");
  app.add_option("--join-factor", o.cluster.join_factor, "nearest-core: multiple of a core's longest internal MST edge");
  app.add_option("--join-search", o.cluster.join_search,
                 "the join's nearest core row: exact, tree (a search tree over the cores, approximate) or auto "
                 "(exact up to 1e10 row pairs)");
  app.add_option("--join-checks", o.cluster.join_checks, "--join-search tree: leaves searched a row");
  app.add_option("--core-k", o.core_k, "mutual-reachability MST with this k (0: plain distance)");
  app.add_option("--mst", o.mst,
                 "exact (default), approx (kNN graph + Kruskal, pieces joined exactly) or auto (exact up to " +
                     std::to_string(percepts::kAutoExactRows) + " vectors)");
  app.add_option("--mst-k", o.mst_k, "approx: neighbours per vector in the kNN graph");
  app.add_option("--branching", o.tree.branching, "search tree: centres per node");
  app.add_option("--leaf-size", o.tree.leaf_size, "search tree: largest leaf");
  app.add_option("--min-blob-size", o.perceive.blobs.min_blob_size, "classifier chunks: smallest blob in windows");
  app.add_option("--max-chunks", o.perceive.max_chunks,
                 "classifier chunks: offer only the K of largest area x idf (default 3; 0: every chunk, the paper)");
  add_chunk_options(app, o.perceive.blobs);
  add_feature_options(app, o.params);
}

// After parsing: the cut rule (--clusters implies longest-edges) and the keypoint units' defaults.
inline void finish_percept_options(const CLI::App& app, BuildOptions& o, const std::string& cut) {
  refuse_window_options(o.params, [&app](const std::string& opt) { return app.count(opt) > 0; });
  o.cluster.rule = o.cluster.clusters > 0 ? "longest-edges" : cut;
  apply_unit_defaults(o, app.count("--min-cluster-rows") + app.count("--min-cluster-size") > 0,
                      app.count("--max-chunks") > 0);
}

// --wm-test-prior: "off" (NaN) or a finite number (InputError naming the option otherwise).
inline double parse_test_prior(const std::string& v) {
  if (v == "off") return std::numeric_limits<double>::quiet_NaN();
  const std::optional<double> p = util::whole_number(v);
  if (!p || !std::isfinite(*p)) throw util::InputError("--wm-test-prior: '" + v + "' is neither a finite number nor off");
  return *p;
}

// "on" / "off" (InputError naming the option otherwise).
inline bool parse_on_off(const std::string& v, const std::string& option) {
  if (v == "on") return true;
  if (v == "off") return false;
  throw util::InputError(option + ": '" + v + "' is neither on nor off");
}

// The working memory and the training protocol (the capacity is the caller's: --wm-size or
// --wm-sizes).
inline void add_classifier_options(CLI::App& app, ClassifierOptions& c) {
  app.add_option("--epsilon", c.epsilon, "exploration probability while training");
  app.add_option("--alpha", c.alpha, "TD learning rate of the WM");
  app.add_option("--train-trials", c.train_trials,
                 "training trials, alternating target / non-target; 0 = auto (default): 80, or 2 x the larger "
                 "class's images when that is more, so every labelled image is trained on");
  app.add_flag("--separate-start-unit", c.separate_start_unit, "WM fix flag (docs/wm.md); off = faithful");
  app.add_option("--wm-mode", c.wm_mode, "WM learning: reliable (default, docs/wm.md) or faithful (the paper, WMtk)");
  app.add_option("--wm-area-levels", c.wm_area_levels,
                 "WM chunk types: percept x this many area levels (quantiles of the training chunks' areas); 1 = the paper");
  app.add_option("--wm-or-code", c.wm_or_code,
                 "WM critic's OR code: none (default), max or noisy-or (a weight per chunk type, shared by the contents holding it)");
  app.add_option_function<std::string>(
      "--wm-test-prior", [&c](const std::string& v) { c.wm_test_prior = parse_test_prior(v); },
      "WM: after training, contents re-expressed with this prior instead of the optimistic start: P or off (default 0.5 with --wm-mode reliable, off with faithful)");
  app.add_option("--wm-vote-rule", c.wm_vote_rule,
                 "WM decision: count (the paper: more _L than _NL chunks held), sum (the sign of the summed values of the frame's one-chunk _L minus _NL contents) or joint (the same sum weighted by idf x area, whose terms learn together the error of their weighted mean: a linear critic's TD step)");
  app.add_option_function<std::string>(
      "--wm-full-information", [&c](const std::string& v) { c.wm_full_information = parse_on_off(v, "--wm-full-information"); },
      "WM learning: on = every one-chunk content of a frame also learns the reward it would have earned; off (the paper): only the held content (default on with --wm-mode reliable, off with faithful)");
  app.add_option("--baseline-input", c.baseline_input,
                 "perceptron / SVM input: tfidf (default: idf-weighted percept areas), area or presence (the paper)");
  app.add_option("--baseline-threshold", c.baseline_threshold,
                 "perceptron / SVM thresholds: fitted (the paper: as trained) or cv (moved to the best balanced accuracy over held-out blocks of the training images)");
  app.add_option("--wm-threshold", c.wm_threshold,
                 "WM margin threshold of the summed rules (sum, joint): cv (default: as --baseline-threshold cv) or fitted (0, the rule as written); the count rule has none");
  app.add_option("--wm-solver", c.wm_solver,
                 "joint rule's learning: lstd (default: after the online pass, the ridge-regularised least-squares TD solution over the training trials) or online (the TD steps of one pass only)");
  app.add_option("--wm-ridge", c.wm_ridge,
                 "--wm-solver lstd: the ridge, relative to the trials' mean squared term norm, > 0 (default 20)");
  app.add_option("--wm-mean", c.wm_mean,
                 "joint rule's weighted mean: frame (default: over the frame, its unassigned windows terms of value 0) or chunks (over the chunks only)");
  app.add_option("--svm-c", c.svm_c, "the SVM's penalty C (eq. 10), > 0; 1 = the paper's");
}

}  // namespace wmscene::pipeline
