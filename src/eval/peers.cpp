// PeerOptions, describe_frame and make_peer (eval/peers.hpp), with the checks the peer files
// share (peers_internal.hpp); the peers themselves are in peers_orb.cpp, peers_colour.cpp and
// peers_window.cpp, the TF-IDF index in peers_tfidf.cpp, the vocabulary tree in
// peers_vocabulary.cpp.
#include "eval/peers.hpp"

#include "eval/peers_internal.hpp"
#include "util/error.hpp"

namespace wmscene::eval {

using util::require;

namespace {

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

namespace detail {

void check_descriptors(const cv::Mat& m, const std::string& what) {
  if (m.empty()) return;
  require(m.type() == CV_8UC1 && m.cols == kDescriptorBytes, what,
          "ORB descriptors must be N x 32 CV_8U, got " + std::to_string(m.rows) + " x " +
              std::to_string(m.cols) + " of type " + std::to_string(m.type()));
}

void check_frames(const std::vector<const FrameDescriptors*>& frames, const std::string& peer) {
  require(!frames.empty(), peer + " peer: train", "no training frames");
  for (size_t i = 0; i < frames.size(); ++i)
    require(frames[i] != nullptr, peer + " peer: train", "training frame " + std::to_string(i) + " is null");
}

void require_trained(bool trained, const std::string& peer) {
  if (!trained) throw util::Error(peer + " peer: similarities() before train()");
}

}  // namespace detail

using namespace detail;

// ---- options ------------------------------------------------------------------------------

void PeerOptions::Check() const {
  require(orb_features >= 1 && orb_features <= 100000, "PeerOptions.orb_features",
          "must be in [1, 100000], got " + std::to_string(orb_features));
  require(ratio > 0.0 && ratio <= 1.0, "PeerOptions.ratio", "must be in (0, 1], got " + std::to_string(ratio));
  VocabularyOptions v;
  v.branching = vocabulary_branching;
  v.depth = vocabulary_depth;
  v.iterations = kmeans_iterations;
  v.seed = seed;
  v.Check();
  require(hsv_h >= 1 && hsv_h <= 180, "PeerOptions.hsv_h", "must be in [1, 180], got " + std::to_string(hsv_h));
  require(hsv_s >= 1 && hsv_s <= 256, "PeerOptions.hsv_s", "must be in [1, 256], got " + std::to_string(hsv_s));
  require(hsv_v >= 1 && hsv_v <= 256, "PeerOptions.hsv_v", "must be in [1, 256], got " + std::to_string(hsv_v));
  require(dense_step >= 1 && dense_step <= 1024, "PeerOptions.dense_step", "must be in [1, 1024], got " + std::to_string(dense_step));
  require(dense_size >= 8 && dense_size <= 255, "PeerOptions.dense_size", "must be in [8, 255], got " + std::to_string(dense_size));
}

// ---- per-frame descriptors ----------------------------------------------------------------

FrameDescriptors describe_frame(const cv::Mat& bgr, const PeerOptions& options) {
  options.Check();
  require(!bgr.empty(), "describe_frame", "empty frame");
  require(bgr.type() == CV_8UC3, "describe_frame",
          "frame must be 8-bit BGR (CV_8UC3), got type " + std::to_string(bgr.type()));
  FrameDescriptors out;
  describe_orb(bgr, options, out);
  out.hsv = hsv_histogram(bgr, options);
  return out;
}

// ---- names and factory -------------------------------------------------------------------

const std::vector<std::string>& peer_names() {
  static const std::vector<std::string> names{"orb", "orb_bow", "dense_orb", "hsv", "percepts_tfidf", "window_nn"};
  return names;
}

std::unique_ptr<RetrievalPeer> make_peer(const std::string& name, const PeerOptions& options) {
  options.Check();
  if (name == "orb") return make_orb_peer(options);
  if (name == "orb_bow") return make_orb_bow_peer(options);
  if (name == "dense_orb") return make_dense_orb_peer(options);
  if (name == "hsv") return make_hsv_peer();
  if (name == "percepts_tfidf") return make_percepts_tfidf_peer();
  if (name == "window_nn") return make_window_nn_peer();
  throw util::InputError("peer '" + name + "': unknown; valid names: " + join(peer_names()));
}

}  // namespace wmscene::eval
