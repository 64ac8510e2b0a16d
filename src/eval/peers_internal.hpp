// What the peer files (peers*.cpp) share and the users of eval/peers.hpp do not need: the
// checks every peer makes, 256-bit descriptors with their Hamming distance, each family's part
// of describe_frame, and the factories make_peer (peers.cpp) calls.
#pragma once
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "eval/peers.hpp"

namespace wmscene::eval::detail {

constexpr int kDescriptorBytes = 32;

// Throws InputError unless m is an N x 32 CV_8U descriptor matrix (or empty).
void check_descriptors(const cv::Mat& m, const std::string& what);
// Throws InputError for no training frames or a null one.
void check_frames(const std::vector<const FrameDescriptors*>& frames, const std::string& peer);
// Throws util::Error unless trained (similarities() before train()).
void require_trained(bool trained, const std::string& peer);

// A 32-byte ORB descriptor as four 64-bit words.
struct Bits {
  uint64_t w[4];
  bool operator==(const Bits& o) const {
    return w[0] == o.w[0] && w[1] == o.w[1] && w[2] == o.w[2] && w[3] == o.w[3];
  }
};

inline int hamming(const Bits& a, const uint64_t* b) {
  return __builtin_popcountll(a.w[0] ^ b[0]) + __builtin_popcountll(a.w[1] ^ b[1]) +
         __builtin_popcountll(a.w[2] ^ b[2]) + __builtin_popcountll(a.w[3] ^ b[3]);
}
inline int hamming(const Bits& a, const Bits& b) { return hamming(a, b.w); }

inline Bits load_bits(const uint8_t* p) {
  Bits b;
  std::memcpy(b.w, p, sizeof b.w);
  return b;
}

// ---- the families (peers_orb.cpp, peers_colour.cpp, peers_window.cpp) ----

// out.orb (detected ORB keypoints) and out.dense_orb (the dense grid) of an 8-bit BGR frame.
void describe_orb(const cv::Mat& bgr, const PeerOptions& options, FrameDescriptors& out);
// The whole-frame HSV histogram of an 8-bit BGR frame (FrameDescriptors::hsv).
std::vector<float> hsv_histogram(const cv::Mat& bgr, const PeerOptions& options);

std::unique_ptr<RetrievalPeer> make_orb_peer(const PeerOptions& options);
std::unique_ptr<RetrievalPeer> make_dense_orb_peer(const PeerOptions& options);
std::unique_ptr<RetrievalPeer> make_orb_bow_peer(const PeerOptions& options);
std::unique_ptr<RetrievalPeer> make_hsv_peer();
std::unique_ptr<RetrievalPeer> make_percepts_tfidf_peer();
std::unique_ptr<RetrievalPeer> make_window_nn_peer();

}  // namespace wmscene::eval::detail
