// What the evaluate*.cpp files share and the users of eval/evaluate.hpp do not need: the frames
// of a run and its splits (evaluate_inputs.cpp), a frame as one model perceives it and the
// tallies every split adds to (evaluate_split.cpp), and the results made of them
// (evaluate_output.cpp). evaluate.cpp runs the steps in order.
#pragma once
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "eval/evaluate.hpp"
#include "eval/masks.hpp"
#include "model/model.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/perceiver.hpp"

namespace wmscene::eval::detail {

constexpr size_t kNoFrame = static_cast<size_t>(-1);

// The key of a file path in the corpus (canonical where it can be, else lexically normal).
std::string path_key(const std::string& path);

// ---- the frames and the splits (evaluate_inputs.cpp) ----

// A frame with labels: its corpus index and one 0/1 label per target.
struct Labelled {
  size_t corpus = 0;
  std::vector<bool> label;
};

// Frames of a protocol step: percepts learned from percept_frames (corpus indices), the
// classifiers and peers trained on train, test scored (indices into the labelled lists).
struct Split {
  std::vector<size_t> percept_frames;
  std::vector<size_t> train, test;
};

// The frames of a run, read from the options' label CSVs and image lists.
struct Frames {
  std::vector<std::string> files;           // the corpus, in order
  std::map<std::string, size_t> corpus_of;  // path key -> corpus index
  std::vector<Labelled> train, test;        // labelled frames (leave-one-out: the same list)
  std::vector<size_t> percept_frames;       // corpus indices the percepts are learned from
};

// Reads and checks every label CSV and image list of o; sets res.protocol, res.margin_files
// and res.scored_files. percepts_from_all: leave-one-out with one model of every frame
// (--percepts all or --model). InputError naming the option for bad input.
Frames read_frames(const EvaluateOptions& o, bool percepts_from_all, EvaluationResult& res);

// The protocol's splits: one for two passes; leave-one-out, one per fold (frame i in fold
// i % K), the first holding every percept frame when percepts_from_all, else each fold the
// percept frames it does not hold out. InputError when a split's training frames lack a target
// or another frame of a column.
std::vector<Split> make_splits(const EvaluateOptions& o, const Frames& frames, bool percepts_from_all);

// ---- one split (evaluate_split.cpp) ----

// A frame as one model perceives it.
struct Perceived {
  std::vector<std::string> chunks;  // percept name per chunk
  std::vector<double> areas;        // per chunk: its share of the frame's windows
  std::vector<int> tokens;          // percept id per assigned window
  std::vector<size_t> nearest_frames;  // per window: corpus index of its nearest row's frame (kNoFrame: none)
  size_t windows = 0, unassigned = 0;
  double labels_ms = 0, blobs_ms = 0;
  // Kept when the masks are measured (Tally::mask_files): the units' labels, and where they are:
  // the window grid, or for keypoint units their positions.
  std::vector<int> labels;
  features::WindowGrid grid;
  std::vector<float> points;
};
using PerceivedFrames = std::map<size_t, Perceived>;  // corpus index -> the frame as perceived

// Per method: decisions and scores per seed and scored frame.
struct Accumulator {
  std::vector<std::vector<bool>> decisions;
  std::vector<std::vector<double>> values;
  Accumulator() = default;
  Accumulator(int seeds, size_t frames)
      : decisions(size_t(seeds), std::vector<bool>(frames, false)), values(size_t(seeds), std::vector<double>(frames, 0)) {}
};

// What the splits add to, over the run's scored frames (Frames::test).
struct Tally {
  // wm<L> per capacity of o.wm_sizes, perceptron, svm; every method an accumulator per target
  // (online only with learn), every peer of o.peers one per target.
  Tally(const EvaluateOptions& o, size_t scored_frames, bool learn);
  std::vector<std::string> classifier_names;
  std::vector<std::map<std::string, Accumulator>> frozen, online, peers;  // per target
  std::vector<double> chunks_per_frame, labels_ms, blobs_ms, features_ms;  // per scored frame
  std::vector<std::vector<double>> vote_ms;  // per capacity, per scored frame
  size_t windows = 0, unassigned = 0;        // over the scored frames
  std::vector<LandmarkPercept> landmarks;    // per target, summed over splits
  // The masks: per scored frame its mask file (empty: not measured), and every scored unit's
  // (model, percept, class); the seconds spent reading masks and finding the units' classes.
  std::vector<std::string> mask_files;
  std::vector<MaskUnit> mask_units;
  double mask_seconds = 0;
};

// The mask file of every scored frame (Frames::test order), checked before the long work, or
// none when the masks are not measured (EvaluateOptions::masks): "off"; "auto" with a frame
// without its mask (a note in res.notes when some have one). InputError naming the file: with
// "on" the first missing mask; any mask that cannot be read, is not 8-bit one-channel, or
// differs in size from its frame.
std::vector<std::string> scored_masks(const EvaluateOptions& o, const Frames& frames, EvaluationResult& res);

// Perceives the split's training and test frames with the split's model m; the test frames'
// chunks, timings and windows go into tally, and with tally.mask_files their units' classes
// (as MaskUnit with model model_key: the split's own model, or one shared model's key).
PerceivedFrames perceive_split(const Frames& frames, const pipeline::FeatureCorpus& corpus, const model::Model& m,
                               const pipeline::Perceiver& perceiver, const Split& sp, Tally& tally,
                               uint32_t model_key = 0);
// Every target's landmark percept of the split (chosen on its training frames) and its presence
// in the split's test frames, into tally.landmarks.
void add_landmarks(const Frames& frames, const Split& sp, const PerceivedFrames& seen, Tally& tally);
// Trains the classifiers of every target on the split's training frames (vocab and idf: the
// split's model) and records their decisions on its test frames: frozen and, with learn, online.
void score_classifiers(const EvaluateOptions& o, bool learn, const Frames& frames, const Split& sp,
                       const PerceivedFrames& seen, const std::vector<std::string>& vocab,
                       const std::vector<double>& idf, Tally& tally);
// Trains every peer on the split's training frames and records its decisions on the test
// frames. desc: the pixel peers' descriptors per corpus index.
void score_peers(const EvaluateOptions& o, const Frames& frames, const Split& sp, const PerceivedFrames& seen,
                 const std::map<size_t, FrameDescriptors>& desc, Tally& tally);

// ---- results (evaluate_output.cpp) ----

// A method's result from its accumulator: the first seed's scores, decisions and curve; the
// metrics as means over seeds (NaN ones left out).
MethodResult method_result(const std::string& name, const Accumulator& a, const std::vector<bool>& truth);
// EvaluationResult::settings: the feature parameters, the cut and the classifiers' options.
std::string describe_settings(const EvaluateOptions& o, const features::FeatureParams& params);

}  // namespace wmscene::eval::detail
