// The HDF5 model file (docs/model-format.md): feature parameters, the labelled database,
// the percept table, the search tree, and when trained the working memory and the baselines.
// Written to a temporary file and renamed; every load checks shapes, types and index bounds
// and names the bad field. load_model reads the HDF5 file in a child process (libhdf5 is not
// safe on hostile files) and validates what the child sends back (docs/reliability.md).
#pragma once
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "baselines/baselines.hpp"
#include "features/feature_set.hpp"
#include "features/params.hpp"
#include "index/search_tree.hpp"
#include "features/keypoints.hpp"
#include "percepts/table.hpp"
#include "util/isolate.hpp"
#include "wm/voting.hpp"

namespace wmscene::model {

// 2: /percepts carries the assignment's gate_distance and max_df (version 1 files load with
// neither: no gate, every percept offered as chunks). 3: /percepts:reach, per percept (version
// 1 and 2 files load without it: no per-percept bound); /features may say units orb. 4: the
// voter's vote_rule and full_information (older files: the paper's count, off). 5: a keypoint
// model's /database is its descriptors' bits (older keypoint files: the CSR arrays, still read).
// 6: a model that a version-5 reader would misread without noticing, because that reader skips
// the attributes it does not know: the voter's joint_mean "frame" (2026-12-24) or a keypoint
// pyramid other than cv::ORB's 8 x 1.2 (orb_levels / orb_scale, 2026-12-25). Any other model is
// still written as version 5 (written_format_version), so older readers keep reading it. The
// percepts' match_ratio (2026-12-25) is such an attribute too.
constexpr int kModelFormatVersion = 6;
constexpr int kOldestModelFormatVersion = 1;

using Percept = percepts::Percept;  // percepts/table.hpp: id, name, display colour, size, frames, exemplar

struct Provenance {
  std::vector<std::string> files;   // training images as given
  std::vector<std::string> hashes;  // their content fingerprints
  uint64_t seed = 1;
  std::string tool_version = WMSCENE_VERSION;
  std::string created;              // UTC, ISO 8601
  std::string options;              // the build options as JSON
};

// How a frame's windows become percepts and chunks beyond the nearest-row label
// (docs/percepts.md "the gate", "document frequency").
struct Assignment {
  // A window whose nearest database row is farther than this stays unassigned (infinity: never;
  // the build's join = "gate" sets it).
  double gate_distance = std::numeric_limits<double>::infinity();
  // Percepts present in more than this share of the training frames (walls, floor) label their
  // windows but give no chunk (1: every percept gives chunks).
  double max_df = 1.0;
  // Percepts whose training frames have a neighbour frame (the one before or after it in the
  // training order) holding the same percept in less than this share of them give no chunk:
  // a landmark is seen in runs of consecutive frames, noise in scattered ones (0: every
  // percept; attribute min_persistence, absent: 0).
  double min_persistence = 0.0;
  // Per percept (index label - 1), or empty: a unit takes the percept of its nearest database
  // row only when that row is within this distance (keypoint units: join_factor x the longest
  // MST edge inside the percept's core, docs/percepts.md "Keypoint percepts"; infinity: no bound).
  std::vector<double> reach;
  // Keypoint units, > 0: a unit takes the percept of its nearest database row only when that row
  // is nearer than match_ratio x the nearest row of any other label (unassigned rows included;
  // a distance of 0, a training frame's own keypoint, always passes): a match as distinctive as
  // the ratio test of descriptor matching asks (docs/percepts.md "Keypoint percepts"). 0: off;
  // attribute match_ratio, absent: 0 (models before 2026-12-25, and window models).
  double match_ratio = 0.0;
  // Whether a unit whose nearest database row has label l (1..P) at distance d takes it.
  bool takes(int label, double d) const {
    return label > 0 && d <= gate_distance && (reach.empty() || d <= reach[static_cast<size_t>(label) - 1]);
  }
  // The match-ratio test of a keypoint whose nearest row is `hamming` bits away and the nearest
  // row of another label `other` bits (-1: none).
  bool distinct_match(int hamming, int other) const {
    return match_ratio <= 0.0 || hamming == 0 || other < 0 || double(hamming) < match_ratio * double(other);
  }
};

// How the classifiers' chunks were made from the window labels (build-model's --connectivity,
// --min-blob-size, --chunks, --max-chunks; scene::BlobOptions and PerceiveOptions::max_chunks):
// the runtime makes its chunks the same way unless told otherwise. Absent in a file: these
// defaults (the paper's blobs).
struct ChunkSettings {
  int connectivity = 4;
  int min_blob_size = 1;
  bool merge_percepts = false;  // one chunk per percept present
  int max_chunks = 0;           // 0: every chunk
};

struct Model {
  features::FeatureParams params;
  std::shared_ptr<features::FeatureSet> database;  // every training window (window models; null in keypoint models)
  // Keypoint models: every training keypoint's descriptor, row by row, where a window model has
  // its database (32 bytes a row; a FeatureSet row of 128 bin ids and counts takes about 770).
  std::shared_ptr<const std::vector<features::OrbBits>> keypoint_rows;
  std::vector<int32_t> labels;      // per database row: 0 unassigned, 1..P
  std::vector<int32_t> frame_of;    // per database row: training frame index
  std::vector<Percept> percepts;    // index p - 1 holds percept p
  index::TreeArrays tree;
  index::SearchTreeOptions tree_options;
  Assignment assignment;
  std::optional<wm::Voter> voter;   // trained working memory (voting task)
  std::optional<baselines::Perceptron> perceptron;
  std::optional<baselines::LinearSvm> svm;
  std::string target_column;        // label column the classifiers were trained on
  std::string baseline_input = "presence";  // the perceptron's and SVM's input code (baselines::input_vector)
  ChunkSettings chunks;             // how the classifiers' chunks were made
  Provenance provenance;

  // Rows of the database (window models) or of keypoint_rows (keypoint models); 0 when neither.
  size_t database_rows() const;
  // Whether any classifier was trained (the /classifiers group and its chunk settings exist).
  bool has_classifiers() const { return voter || perceptron || svm; }
  // "unassigned" for 0, else the percept's name; InputError for an unknown label.
  const std::string& percept_name(int label) const;
  std::vector<std::string> percept_names() const;
  // The share of the training frames percept label (1..P) appears in.
  double document_frequency(int label) const;
  // Per percept (index label - 1): log(training frames / frames it appears in), the inverse
  // document frequency of the baselines' tfidf code.
  std::vector<double> idf_weights() const;
  // idf_weights in the order of `names` (percepts of the table; InputError for another name):
  // the voter's term weights (wm::Voter::set_term_idf) in its vocabulary's order.
  std::vector<double> idf_weights(const std::vector<std::string>& names) const;
  // The share of the training frames holding percept label (1..P) whose neighbour frame in the
  // training order (the one before or after) holds it too; 0 for a percept in no frame.
  double persistence(int label) const;
  // Whether percept label gives chunks (its document frequency is at most assignment.max_df and
  // its persistence at least assignment.min_persistence).
  bool offered(int label) const;
  // The search tree over the database (built from the stored arrays, validated).
  index::SearchTree search_tree() const;
};

void save_model(const Model& m, const std::string& path);
// The format_version save_model writes for m: the lowest version whose reader reads all of m
// correctly, 6 or 5 (see kModelFormatVersion).
int written_format_version(const Model& m);

// Reads path in a child process (util::run_isolated: a crash or hang inside libhdf5 on a
// corrupt or hostile file becomes an InputError naming the file), then decodes and validates
// the child's result here (model_from_wire). What the executables call; call it before starting
// threads (see util/isolate.hpp).
Model load_model(const std::string& path, const util::IsolateOptions& options = {});
// The same in this process: read + validate_model. For the child itself and for tests; a
// hostile file can crash libhdf5 (and so this process) here.
Model load_model_in_process(const std::string& path);
// Every check of a model in memory: feature parameters; the database's shapes and values
// against them; labels, frames and percepts against the rows and the percept table; the tree's
// options and every index (SearchTree::check_arrays); the WM's percepts in the percept table.
// (The classifiers check themselves when made: wm::Voter::load / read etc.) InputError naming
// where:/group:field. Both loaders run it.
void validate_model(const Model& m, const std::string& where);

// The wire form (util/wire.hpp) the isolated loader carries from the child; from_wire decodes
// (every read bounds-checked) and then runs validate_model.
std::string model_to_wire(const Model& m);
Model model_from_wire(std::string_view bytes, const std::string& where);

std::string utc_now_iso8601();

}  // namespace wmscene::model
