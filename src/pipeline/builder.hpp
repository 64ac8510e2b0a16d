// build-model: features of a training image set -> exact MST -> percepts -> labelled database
// and search tree -> (optionally) the working memory and baselines trained on labelled images
// -> one HDF5 model, written atomically.
#pragma once
#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "features/params.hpp"
#include "index/search_tree.hpp"
#include "io/frames.hpp"
#include "model/model.hpp"
#include "percepts/approx_mst.hpp"
#include "percepts/cluster.hpp"
#include "percepts/cooccur.hpp"
#include "percepts/distinct.hpp"
#include "percepts/mst.hpp"
#include "pipeline/perceiver.hpp"
#include "wm/voting.hpp"

namespace wmscene::pipeline {

// The reliable mode's test prior in build-model, evaluate and the runtime's models: after training
// every content's value is re-expressed with the prior 0.5 instead of the optimistic start, so a
// content never tried in training (a new combination of percepts) no longer outranks the ones
// with evidence. Measured on frames the model had not seen (docs/results/percepts.md, eleventh
// round): the simulator's frozen drive 210 -> 250 of 300 at W = 3 (the SVM 255), held-out real
// frames and the simulator's second passes within a frame either way. bench-wm-tasks' reliable mode,
// which tests on its training images, keeps it off (docs/results/wm-learning.md).
constexpr double kReliableTestPrior = 0.5;
// The WM capacity of build-model (--wm-size) and the Python build_model: one chunk. With the
// default three chunks a frame it decides held-out frames better than W = 2 or 3 on every place
// benchmark (docs/results/percepts.md, eleventh round: real 7-fold 0.86 against 0.83, real
// leave-one-out 0.81 against 0.68 / 0.71, the simulator's second passes 0.83 against 0.74, the
// frozen drive 255 against 242 / 250 of 300). It cannot hold a conjunction (the paper's
// Experiment 4, where no single chunk tells the place): --wm-size 2 or 3 for such tasks;
// bench-paper's experiments set their capacities themselves.
constexpr int kDefaultWmSize = 1;
// The paper's training trials (80, alternating target / non-target), and the least that
// --train-trials 0 (auto, the default) runs: more only where a class has more than 40 images.
constexpr int kPaperTrainTrials = 80;

struct ClassifierOptions {
  std::string labels_csv;      // label CSV of the training images for the classifiers
  std::string target_column;   // its 0/1 column
  std::string images;          // images of the voting task (DIR or manifest); default: the CSV's files
  int wm_size = kDefaultWmSize;  // working memory capacity W
  double epsilon = 0.0;        // exploration probability while training
  double alpha = 0.1;          // TD learning rate
  double init_mean = 0.25;     // initial weight mean m (paper: 0.25)
  // Training trials, alternating target / non-target, each class's images in turn. 0 (the
  // default, "auto"): the paper's 80, or 2 x the larger class's images when that is more, so that
  // every labelled image is trained on (train_trials_for; a long pass of 900 frames has 1252).
  int train_trials = 0;
  bool separate_start_unit = false;  // the fix flag of docs/wm.md (default off: faithful)
  // reliable (default: measured better on every ground-truth task and on held-out real frames,
  // docs/results/wm-learning.md) | faithful (the paper, WMtk 1.0.5; bench-paper's rows)
  std::string wm_mode = "reliable";
  // Perceptron / SVM input (baselines::input_vector): tfidf (default: measured better on held-out
  // real frames, docs/results/percepts.md) | area | presence (the paper's Experiment 5).
  std::string baseline_input = "tfidf";
  // The perceptron's and SVM's thresholds: fitted (the paper: 0.5 on the perceptron's output, 0
  // on the SVM's decision, as trained) | cv (each moved to the one that maximises balanced
  // accuracy over blocked, stratified k-fold held-out scores of the training images:
  // cross_validated_thresholds).
  std::string baseline_threshold = "fitted";
  // The WM's margin threshold under a summed rule (sum, joint): cv (cross_validated_thresholds,
  // as the baselines'; the default since 2026-12-24) | fitted (0, the rule as written). The count
  // rule has no margin and ignores it. Measured (docs/results/wm-learning.md, thirteenth and
  // fifteenth rounds): level on held-out frames of the place's own building (the real
  // leave-one-out, the simulator's second passes and drives, the real frames under other light),
  // and frames of another building called a place 10 times instead of 62 in 366 decisions.
  std::string wm_threshold = "cv";
  // How the joint rule's values are learned (docs/wm.md "Least-squares TD"): lstd (after the
  // online pass, the ridge-regularised least-squares TD solution over the training trials,
  // wm::Voter::fit_joint_lstd) | online (the normalised TD steps of one pass only). Other rules
  // learn online whatever it says.
  std::string wm_solver = "lstd";
  // lstd: the ridge, relative to the training trials' mean squared term norm (> 0).
  double wm_ridge = 20.0;
  // The joint rule's weighted mean (wm::VoterRules::frame_mean): frame (the frame's unassigned
  // windows count as terms of value 0) | chunks (the mean over the chunks only). Measured
  // (docs/results/wm-learning.md, twentieth round): frames of another building called a place
  // 7 times instead of 18 in 366 decisions, the frames of the place's own building level.
  std::string wm_mean = "frame";
  // The SVM's penalty C of eq. 10 (baselines::SvmOptions; 1: the paper's MATLAB default).
  double svm_c = 1.0;
  // > 1: the WM's chunk types are percept x area level (wm::AreaLevels: quantiles of each
  // percept's chunk areas over the training images); 1 = the paper's percept types.
  int wm_area_levels = 1;
  // The WM critic's OR code over the occupied slots (wm::Options::or_code): none (the paper's
  // voting runs), max or noisy-or: a weight per chunk type shared by every content holding it.
  std::string wm_or_code = "none";
  // The WM's test prior (wm::VotingOptions::test_prior; a value needs --wm-mode reliable).
  // Unset: the mode's default (reliable: kReliableTestPrior, faithful: off); NaN: off.
  std::optional<double> wm_test_prior;
  // The voter's decision rule (wm::VoterRules): count (the paper) | sum | joint. Unset: the units'
  // (windows count, keypoints kKeypointVoteRule: apply_unit_vote_rule).
  std::optional<std::string> wm_vote_rule;
  std::string vote_rule() const { return wm_vote_rule.value_or("count"); }
  // Full-information learning (wm::VoterRules::full_information). Unset: the mode's (reliable
  // on, faithful off).
  std::optional<bool> wm_full_information;
  // What the training uses.
  bool full_information() const;
  // The prior the training applies (NaN: none).
  double test_prior() const;
  bool enabled() const { return !labels_csv.empty(); }
  void Check() const;
};

constexpr double kDefaultMatchRatio = 0.95;

struct BuildOptions {
  std::string images;          // DIR or MANIFEST.csv of training images
  std::string keyframes = "all";  // --keyframes: which of them train the percepts (pipeline/keyframes.hpp)
  std::string out;             // MODEL.h5
  std::string device = "auto";
  std::string features_cache;  // --features-cache DIR: per-frame features read and written there (empty: off)
  uint64_t seed = 1;
  int threads = 2;
  features::FeatureParams params;
  percepts::ClusterOptions cluster;
  int core_k = 0;              // > 0: mutual-reachability MST
  // --mst: exact (Prim, default), approx (kNN graph + Kruskal + exact joins, percepts/approx_mst.hpp)
  // or auto (exact up to percepts::kAutoExactRows vectors); --mst-k: the kNN graph's k.
  std::string mst = "exact";
  int mst_k = 10;
  // Set by build-model's MPI ranks (docs/scale.md): the approximate tree's kNN graph split over
  // the processes. A part other than 0 is a helper: build_model and learn_percepts return after
  // its share of the graph (before the MST when the tree is exact) and write nothing.
  const percepts::KnnShare* knn_share = nullptr;
  index::SearchTreeOptions tree;
  double max_df = 1.0;         // --max-df: percepts in more of the training frames give no chunk
  // --min-persistence: percepts whose frames have a neighbour training frame holding them in less
  // than this share give no chunk (model::Assignment::min_persistence; 0: off, the paper).
  double min_persistence = 0.0;
  // --match-ratio: keypoint units' ratio test (model::Assignment::match_ratio): a keypoint takes
  // its nearest descriptor's percept only when that one is nearer than this x the nearest
  // descriptor of any other label; 0: off; below 0: the default, kDefaultMatchRatio for keypoint
  // units (measured, docs/results/percepts.md twenty-fifth round), off for windows, which refuse
  // a value above 0.
  double match_ratio = -1.0;
  // --landmark-share, --landmark-radius: keypoint percepts seen together, near each other, in
  // at least this Jaccard share of their training frames join into one landmark percept
  // (percepts/cooccur.hpp; a build-time relabelling, the model's format is unchanged). 0: off.
  percepts::GroupOptions landmarks;
  // --percept-rows: all (every training vector is clustered, the paper) or distinct (only the
  // vectors whose best matches lie in few other training frames, percepts/distinct.hpp; the
  // others stay unassigned). --distinct-ratio, --distinct-df: the test's two settings.
  std::string percept_rows = "all";
  percepts::DistinctOptions distinct;
  std::string preview_dir;     // --preview DIR: each image beside its segmentation
  std::string names_csv;       // --names CSV: lines "percept_NN,new_name" renaming percepts
  io::OnBadImage on_bad_image = io::OnBadImage::Fail;
  ClassifierOptions classifiers;
  PerceiveOptions perceive;    // blobs for the classifiers' chunks
  void Check() const;
  void CheckMst() const;       // --core-k, --mst, --mst-k (part of Check)
  void CheckUnits() const;     // what --units orb does not combine with (part of Check)
  double match_ratio_used() const;  // match_ratio as the model gets it (the default resolved)
};

struct StageReport {
  std::string name;
  double seconds = 0;
  double peak_rss_mib = 0;
};

struct BuildReport {
  size_t images = 0, vectors = 0, unassigned = 0;
  int tree_depth = 0;
  size_t tree_nodes = 0;
  std::vector<StageReport> stages;
  std::string summary() const;  // a readable table
};

model::Model build_model(const BuildOptions& options, BuildReport* report = nullptr);

// Keypoint units' defaults (measured with evaluate --units orb and the bench before it,
// docs/results/percepts.md thirteenth, fourteenth and eighteenth rounds): the smallest percept
// kKeypointMinClusterRows descriptors, and every percept present one chunk. 4 since 2026-12-23
// (8 before): a landmark's corner seen in 4 training frames is a percept of its own; with the
// joint vote, real leave-one-out 0.974 / 0.921 -> 0.987 / 0.944 and the simulator's second
// passes 0.954 -> 0.976 frozen, 0.960 -> 0.982 learning, on a fresh seed 0.964 -> 0.976.
constexpr int kKeypointMinClusterRows = 4;
// The keypoint units' vote rule: the joint rule (wm::VoteRule::kJoint). Keypoint frames offer
// about 60 percepts, each a weak cue; on held-out frames a sum of their values decides better
// than the single held chunk (docs/results/wm-learning.md, eighth round: the summed vote, real
// leave-one-out 0.83 / 0.84 -> 0.97 / 0.90), and terms weighted by idf x area that learn the
// error of their weighted mean decide better than terms that each learn alone (tenth round:
// real 0.974 / 0.903 -> 0.974 / 0.921, the simulator's second passes 0.933 -> 0.954 frozen and
// 0.922 -> 0.960 learning, the drive 132 -> 197 of 300 frozen). Windows keep the paper's count:
// few chunks, and a sum cannot use a landmark's absence (exp2-gt 5000 -> 3828 of 5000).
inline const char* const kKeypointVoteRule = "joint";
// The units of build-model, evaluate and the Python build_model when --units is not given
// (since 2026-12-23): keypoints. Measured on frames the model has not seen (docs/results/
// percepts.md, sixteenth round): real leave-one-out 0.97 / 0.90 against windows' 0.78 / 0.86,
// the simulator's second passes 0.93 against 0.57. Windows stay the paper's units and the
// library's (features::FeatureParams, BuildOptions): `--units windows` for coloured,
// untextured landmarks (the paper's experiments; the demo's drive, frozen: 256 against 197 of 300).
inline const char* const kDefaultUnits = "orb";
// For --units orb, the defaults above where the caller did not set the smallest percept or
// --max-chunks itself; nothing for windows.
void apply_unit_defaults(BuildOptions& options, bool min_size_given, bool max_chunks_given);
// The units' vote rule when none was given: keypoint units kKeypointVoteRule, windows the
// paper's count (apply_unit_defaults calls it; evaluate with a keypoint --model too).
void apply_unit_vote_rule(ClassifierOptions& c, const features::FeatureParams& params);

// The training frames of options (--images, then --keyframes), as build_model reads them.
std::vector<std::string> training_files(const BuildOptions& options);

// One share of the features stage of a build split over `parts` processes (build-model's MPI
// ranks, docs/scale.md): the training frames i with i % parts == part that
// options.features_cache (required) has no entry for yet are extracted and written there, 32 at
// a time. Returns how many it extracted. A build_model with the same options then reads every
// frame from the cache, so the model is the single-process one.
size_t cache_feature_share(const BuildOptions& options, int part, int parts);

// The features of a set of frames, extracted once and shared by several models (the folds of
// a leave-one-out evaluation build their percepts from subsets of the same corpus).
struct FeatureCorpus {
  std::vector<std::string> files;                          // as given
  std::vector<std::string> hashes;                         // content fingerprints
  std::vector<features::FrameFeatures> frames;             // per file
  std::vector<std::vector<std::array<float, 3>>> means;    // per file, per window: mean BGR
  std::vector<cv::Mat> images;                             // per file when kept (previews), else empty
  std::vector<double> extract_ms;                          // per file: feature extraction time
  std::string device;                                      // the extractor's device ("cache": none was needed)
  size_t cached = 0;                                       // frames read from the features cache
};

// Extracts the features of files (8-bit BGR, the grid of params). Unreadable images stop the
// run (InputError naming the file) or, with OnBadImage::Skip, are left out with a warning.
// keep_images keeps the decoded frames (for previews). cache_dir (optional, --features-cache):
// frames found there are read instead of extracted (their extract_ms is the read time), the
// others are extracted and written there (pipeline/feature_cache.hpp). prints (optional): the
// files' util::file_fingerprint, when the caller has them already (one per file).
FeatureCorpus extract_corpus(const std::vector<std::string>& files, const features::FeatureParams& params,
                             const std::string& device, io::OnBadImage on_bad_image, bool keep_images = false,
                             const std::string& cache_dir = "", std::vector<std::string> prints = {});

// Percepts of the corpus frames listed in use (indices into corpus.frames, in that order):
// exact MST, the clustering cut and the search tree of options (images, out, classifiers and
// previews are not used). No file is written. report gets the mst / percepts / tree stages.
// base (optional): the MST of a superset of use's frames (corpus_mst); the fold's exact MST is
// then grown around base's edges between kept rows (percepts::MstOptions::forced), which costs
// a fraction of a fresh Prim when few frames are left out. Plain distance (core_k 0) and the
// exact tree only (uses_approx_mst false for the superset's rows).
struct CorpusMst {
  std::vector<size_t> frames;  // corpus frames, in the order of the MST's rows
  percepts::Mst mst;
};
CorpusMst corpus_mst(const FeatureCorpus& corpus, const std::vector<size_t>& use, const BuildOptions& options);
// Whether the features pool segments (--segment-pool segment): learn_percepts then clusters one
// vector per segment, and no base MST over windows applies.
bool pools_segments(const features::FeatureParams& params);
// Whether --mst picks the approximate tree for this many vectors.
bool uses_approx_mst(const BuildOptions& options, size_t vectors);
model::Model learn_percepts(const FeatureCorpus& corpus, const std::vector<size_t>& use, const BuildOptions& options,
                            BuildReport* report = nullptr, const CorpusMst* base = nullptr);

// Trains the working memory and both baselines on labelled images and stores them in m
// (the paper's protocol, wm::voting_schedule's training trials).
void train_classifiers(model::Model& m, const ClassifierOptions& options, const PerceiveOptions& perceive,
                       uint64_t seed, io::OnBadImage on_bad_image);
// The same on images already reduced to their chunks (labels_csv and images of options are
// not read). InputError when a class is missing.
void train_classifiers_on(model::Model& m, const std::vector<wm::VotingImage>& images, const ClassifierOptions& options,
                          uint64_t seed);

// The working memory and both baselines trained with the paper's protocol (the training trials
// of wm::voting_schedule) on images reduced to their chunks, over the vocabulary percepts.
struct VotingClassifiers {
  wm::Voter voter;
  baselines::Perceptron perceptron;
  baselines::LinearSvm svm;
  int correct_while_training = 0;  // the WM's votes during the training trials
  int trials = 0;                  // the training trials run (train_trials_for)
};
// The training trials of ClassifierOptions::train_trials for these images: the number given, or
// for 0 max(80, 2 x the images of the larger class). InputError unless both classes have images.
int train_trials_for(int requested, const std::vector<wm::VotingImage>& images);
// The baselines' cross-validated thresholds (ClassifierOptions::baseline_threshold "cv"): the
// distinct training images of each class are cut into k = min(5, smaller class) contiguous
// blocks (file order: a block is a stretch of the pass); fold f trains a perceptron and an SVM
// on the images outside block f of either class, with vo's schedule and trial count (so its
// perceptron learns as long as the full one), and scores the block's images.
// Returned: the perceptron's net input and the SVM's decision thresholds that maximise balanced
// accuracy over every held-out score (baselines::balanced_threshold, ties nearest 0); {0, 0}
// when a class has fewer than 2 images. The folds train only the classifiers whose threshold
// options asks to cross-validate (baseline_threshold "cv": the perceptron and the SVM;
// wm_threshold "cv" under a summed rule: the WM); the others' thresholds stay 0.
struct BaselineThresholds {
  double perceptron = 0, svm = 0, wm = 0;  // wm: the voter's margin (its summed rules)
  int folds = 0;
};
BaselineThresholds cross_validated_thresholds(const std::vector<std::string>& percepts,
                                              const std::vector<wm::VotingImage>& images, const wm::VotingOptions& vo,
                                              const ClassifierOptions& options, const std::vector<double>& idf,
                                              uint64_t seed);
// idf: per vocabulary percept, for the baselines' tfidf code and the WM's joint-rule term weights
// (Model::idf_weights; empty: idf 1 for the voter).
VotingClassifiers train_voting_classifiers(const std::vector<std::string>& percepts,
                                           const std::vector<wm::VotingImage>& images,
                                           const ClassifierOptions& options, uint64_t seed,
                                           const std::vector<double>& idf = {});
// The voting options of options (capacity, alpha, epsilon, init, fix flag, trials, seed) over
// the vocabulary percepts: what train_voting_classifiers uses. The joint rule gets one training
// pass whatever the mode (its replays changed nothing; docs/wm.md "The joint rule").
wm::VotingOptions voting_options(const std::vector<std::string>& percepts, const ClassifierOptions& options,
                                 uint64_t seed);

// Renames percepts from a CSV of "old,new" lines (a header "percept,name" is allowed);
// InputError naming the file and line for unknown or duplicate names.
void rename_percepts(model::Model& m, const std::string& names_csv);

// The images of DIR (sorted) or of a manifest CSV (its `file` column).
std::vector<std::string> resolve_images(const std::string& spec);

// Renders a training image beside its segmentation (percept colours; unassigned grey).
cv::Mat segmentation_image(const model::Model& m, const cv::Mat& bgr, const features::WindowGrid& grid,
                           const std::vector<int32_t>& window_labels);
// Keypoint units: a disc in its percept's colour at each keypoint (points: x, y pairs), a small
// grey dot for an unassigned one; InputError for a label outside the model's percepts.
void draw_keypoint_labels(cv::Mat& img, const model::Model& m, const std::vector<float>& points,
                          const std::vector<int32_t>& labels);
// A training image beside its keypoints in percept colours over the image dimmed.
cv::Mat keypoint_image(const model::Model& m, const cv::Mat& bgr, const std::vector<float>& points,
                       const std::vector<int32_t>& labels);

}  // namespace wmscene::pipeline
