// Retrieval peers of `evaluate`: methods that, for a test frame, give a similarity to every
// training frame (the evaluator takes the best training frame's label and scores the
// similarities itself). Six peers share one interface:
//   orb             ORB descriptors, brute-force Hamming 2-NN, Lowe ratio test; similarity =
//                   number of good matches
//   orb_bow         bag of ORB words through a vocabulary tree (hierarchical k-majority),
//                   TF-IDF, L1-normalised vectors, L1 score (the scoring DBoW2 uses)
//   hsv             whole-frame HSV histogram; similarity = 1 - 0.5 * L1 distance
//   dense_orb       ORB descriptors at a fixed grid (every dense_step pixels, patch dense_size),
//                   not at detected corners: each query descriptor's nearest training
//                   descriptor over all training frames (Hamming, Lowe ratio against the
//                   second nearest) votes for its frame; similarity = share of the votes. A
//                   window-grid descriptor of gradient geometry (the binary tests of ORB),
//                   beside the colour histogram and Gabor energy of the window features
//   window_nn       each window votes for the training frame of its nearest database row (the
//                   model's search): whether the window features carry the place before the
//                   percepts quantise them
//   percepts_tfidf  bags of window percept ids (FrameDescriptors::tokens), TF-IDF, cosine
// Descriptors are computed once per frame (describe_frame) and shared by every fold; a peer
// is trained on any subset of them (a leave-one-out fold trains on all frames but one).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace wmscene::eval {

struct PeerOptions {
  int orb_features = 1000;         // ORB keypoints per frame (cv::ORB::create(orb_features))
  double ratio = 0.75;             // Lowe ratio: a match is good when d1 < ratio * d2
  int vocabulary_branching = 10;   // orb_bow: children per vocabulary tree node (k)
  int vocabulary_depth = 4;        // orb_bow: levels below the root (L); at most k^L words
                                   // (4 beat 3 on the shared hallway's leave-one-out)
  int kmeans_iterations = 10;      // orb_bow: k-majority iterations per node (cap)
  int hsv_h = 16;                  // hsv: hue bins (OpenCV hue, 0..179)
  int hsv_s = 4;                   // hsv: saturation bins
  int hsv_v = 4;                   // hsv: value bins
  uint64_t seed = 1;               // orb_bow: k-means++ seeding (same inputs + seed = same tree)
  int dense_step = 10;             // dense_orb: grid step in pixels (the windows' shift M)
  int dense_size = 31;             // dense_orb: ORB patch side; grid points keep that far from the border
  // Throws util::InputError naming the first field out of range.
  void Check() const;
};

// What every peer needs of one frame, computed once.
struct FrameDescriptors {
  cv::Mat orb;                // N x 32 CV_8U ORB descriptors (N may be 0: an empty Mat)
  cv::Mat dense_orb;          // M x 32 CV_8U ORB descriptors at the dense grid (dense_orb)
  std::vector<float> hsv;     // hsv_h * hsv_s * hsv_v bins, index (h * hsv_s + s) * hsv_v + v,
                              // summing to 1
  std::vector<int> tokens;    // percepts_tfidf: the percept id of every assigned window, >= 0;
                              // filled by the caller, describe_frame leaves it empty
  std::vector<int> votes;     // window_nn (a query): per window, the position in the training
                              // list of the frame holding its nearest database row, -1 none;
                              // filled by the caller
};

// ORB descriptors and the HSV histogram of an 8-bit BGR frame (CV_8UC3). Throws
// util::InputError for an empty frame or another type.
FrameDescriptors describe_frame(const cv::Mat& bgr, const PeerOptions& options);

// A retrieval method: trained on a set of frames, it scores a query against each of them.
// similarities() is const and safe to call from several threads at once after train().
class RetrievalPeer {
 public:
  virtual ~RetrievalPeer() = default;
  // "orb", "orb_bow", "hsv", "dense_orb", "window_nn" or "percepts_tfidf".
  virtual std::string name() const = 0;
  // Learns from frames.size() >= 1 training frames (non-null; they must outlive the peer or
  // the next train()). Replaces what an earlier train() learned. Throws util::InputError for
  // no frames, a null frame or descriptors the peer cannot use.
  virtual void train(const std::vector<const FrameDescriptors*>& frames) = 0;
  // One similarity per training frame, in training order (size = frames.size() of train());
  // higher = more alike. Throws util::Error before train(), util::InputError for a query the
  // peer cannot use.
  virtual std::vector<double> similarities(const FrameDescriptors& query) const = 0;
};

// The valid peer names, in the order of the header comment.
const std::vector<std::string>& peer_names();

// A new, untrained peer. Throws util::InputError naming the valid names for an unknown name,
// or for options that fail Check().
std::unique_ptr<RetrievalPeer> make_peer(const std::string& name, const PeerOptions& options);

// ---- TF-IDF over bags of word ids (orb_bow's words, percepts_tfidf's percepts) -------------

// A sparse vector: (word id, value) pairs, ids strictly ascending, values non-zero.
using SparseVector = std::vector<std::pair<int, double>>;

// How TF-IDF vectors are normalised and compared.
enum class TfidfScore {
  L1,      // vectors L1-normalised; score = 0.5 * sum over shared words of
           // (|a_i| + |b_i| - |a_i - b_i|), which is 1 - 0.5 * |a - b|_1 for two non-zero
           // vectors (DBoW2's L1 score, in [0, 1]) and 0 when either vector is zero
  Cosine,  // vectors L2-normalised; score = dot product = cosine (0 when either is zero)
};

// TF-IDF weighting learned from a set of documents: idf_i = log(N / n_i) with N documents and
// n_i of them containing word i (0 for a word in no document, so also 0 for a word in every
// document); a bag's vector has tf_i * idf_i with tf_i = count of i / words in the bag, then
// normalised as the score asks (left zero when every weight is 0).
class TfidfIndex {
 public:
  // vocabulary_size > 0 word ids [0, vocabulary_size). Throws util::InputError otherwise.
  TfidfIndex(int vocabulary_size, TfidfScore score);

  // documents.size() = N >= 1 bags; each bag lists word ids in [0, vocabulary_size) with
  // repeats (an empty bag is allowed). Learns idf and keeps every document's vector.
  // Throws util::InputError for no documents or a word id out of range.
  void train(const std::vector<std::vector<int>>& documents);
  bool trained() const { return !idf_.empty(); }

  int vocabulary_size() const { return vocabulary_size_; }
  TfidfScore score_kind() const { return score_; }
  size_t documents() const { return document_vectors_.size(); }
  // vocabulary_size() weights (empty before train()).
  const std::vector<double>& idf() const { return idf_; }
  // The normalised vector of training document d < documents().
  const SparseVector& document_vector(size_t d) const { return document_vectors_.at(d); }

  // The normalised TF-IDF vector of a bag of word ids in [0, vocabulary_size). Throws
  // util::Error before train(), util::InputError for an id out of range.
  SparseVector vector(const std::vector<int>& bag) const;
  // The score of two normalised vectors (see TfidfScore).
  double score(const SparseVector& a, const SparseVector& b) const;
  // score(vector(bag), document_vector(d)) for every training document (size = documents()).
  std::vector<double> similarities(const std::vector<int>& bag) const;

 private:
  int vocabulary_size_;
  TfidfScore score_;
  std::vector<double> idf_;
  std::vector<SparseVector> document_vectors_;
};

// ---- vocabulary tree over binary descriptors (orb_bow) --------------------------------------

struct VocabularyOptions {
  int branching = 10;    // k: children per node
  int depth = 4;         // L: levels below the root; at most k^L leaves (words)
  int iterations = 10;   // k-majority iterations per node (cap; stops early when stable)
  uint64_t seed = 1;     // k-means++ seeding
  void Check() const;    // throws util::InputError naming the field
};

// A hierarchical k-majority tree over 32-byte binary descriptors (ORB): every node splits its
// descriptors into up to k clusters (k-means++ seeding, Hamming distance, centres = bitwise
// majority of their members), down to L levels; the leaves are the words. A node with at most
// k distinct descriptors gets one child per distinct descriptor; a node whose descriptors are
// all equal is a leaf. A descriptor's word is found by descending to the nearest child
// (Hamming; the first child on a tie) at every level, the same rule that split the training
// descriptors, so a copy of a training descriptor lands in that descriptor's leaf.
class VocabularyTree {
 public:
  // Learns the tree from descriptors: M >= 1 rows x 32 CV_8U. The same descriptors and
  // options give the same tree. Throws util::InputError for bad options or descriptors.
  void build(const cv::Mat& descriptors, const VocabularyOptions& options);
  bool built() const { return !nodes_.empty(); }
  // Number of leaves (words), <= k^L.
  int words() const { return words_; }
  // Number of nodes, root included.
  size_t nodes() const { return nodes_.size(); }
  // The word of every training descriptor as the build split it (size M of build()).
  const std::vector<int>& training_words() const { return training_words_; }
  // The word in [0, words()) of one 32-byte descriptor. Throws util::Error before build().
  int word(const uint8_t* descriptor) const;
  // The word of every row of descriptors (N x 32 CV_8U, N may be 0; size N). Throws
  // util::InputError for another shape.
  std::vector<int> words_of(const cv::Mat& descriptors) const;

 private:
  struct Node {
    uint64_t centre[4] = {0, 0, 0, 0};  // the 256-bit centre
    int first_child = -1;               // children are nodes first_child .. + child_count - 1
    int child_count = 0;                // 0: a leaf
    int word = -1;                      // leaves: the word id (leaves in depth-first order)
  };
  std::vector<Node> nodes_;
  std::vector<int> training_words_;
  int words_ = 0;
};

}  // namespace wmscene::eval
