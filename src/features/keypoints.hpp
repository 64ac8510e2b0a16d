// Keypoint units (FeatureParams::units = "orb", docs/features.md "Keypoint units"): an ORB
// descriptor at each detected keypoint is a row of a FeatureSet whose histogram holds one count
// in bin b for each set bit b of its 256 bits (window_pixels 256, no texture). The distance of
// DESIGN.md on such rows is sqrt(Hamming) / 256 (bits_distance), so the exact MST, the cut, the
// percept table and the model file take them unchanged; the fast paths below work on the bits
// packed into 64-bit words and return that same distance.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#if defined(__AVX512F__) && defined(__AVX512VPOPCNTDQ__)
#include <immintrin.h>
#endif

#include "features/feature_set.hpp"
#include "features/params.hpp"

namespace wmscene::features {

constexpr int kOrbWords = FeatureParams::kOrbBits / 64;
using OrbBits = std::array<uint64_t, kOrbWords>;

// The ORB keypoints of an 8-bit BGR frame (cv::ORB with nfeatures = params.keypoints, FAST
// threshold params.fast_threshold, a pyramid of params.orb_levels levels params.orb_scale apart
// and OpenCV's other defaults: Harris ranking, patch 31), one row each in
// OpenCV's order; points holds each keypoint's x, y. The grid is the frame's pixel grid (window 1,
// shift 1), so chunk boxes are in pixels. A frame too small for a keypoint has no rows. A frame
// whose longer side exceeds params.keypoint_side is detected on its INTER_AREA reduction to that
// side; the points are mapped back to the frame's pixels.
FrameFeatures extract_keypoints(const cv::Mat& bgr8, const FeatureParams& params);

// The bits of row r of a keypoint set (bit b: word b / 64, bit b % 64). InputError naming where
// when the set is not one (256 bins, window_pixels 256, no texture, every count 1).
std::vector<OrbBits> pack_bits(const FeatureSet& set, const std::string& where);
// An ORB descriptor as bits (byte j, bit i is bit 8 j + i).
OrbBits bits_of_descriptor(const uint8_t* bytes);
// The row of a FeatureSet for those bits (ascending set bits, count 1 each).
void append_bits_row(FeatureSet& set, const OrbBits& bits);

// The keypoint set of these rows (pack_bits' inverse: the set on which DESIGN.md's distance is
// the reference the popcount paths are tested against), and the rows as 4 words each, row by row
// (how a keypoint model stores its database: 32 bytes a row instead of the set's CSR arrays);
// words_to_bits: InputError naming where unless the length is a multiple of 4.
FeatureSet keypoint_set(const std::vector<OrbBits>& rows);
std::vector<uint64_t> bits_to_words(const std::vector<OrbBits>& rows);
std::vector<OrbBits> words_to_bits(const std::vector<uint64_t>& words, const std::string& where);

// The DESIGN.md distance of two keypoint rows from their Hamming distance.
inline double bits_distance(int hamming) { return std::sqrt(double(hamming)) / FeatureParams::kOrbBits; }

inline int hamming(const OrbBits& a, const OrbBits& b) {
  int h = 0;
  for (int w = 0; w < kOrbWords; ++w) h += __builtin_popcountll(a[size_t(w)] ^ b[size_t(w)]);
  return h;
}

#if defined(__AVX512F__) && defined(__AVX512VPOPCNTDQ__)
// Word-by-word rows (w[k][j]: word k of row j): the Hamming distances of rows j..j+7 to the
// row whose words q holds broadcast, one 64-bit lane a row. The vector scans (BitsTable and the
// keypoint MST) share it.
inline __m512i hamming8(const uint64_t* const w[kOrbWords], size_t j, const __m512i q[kOrbWords]) {
  static_assert(kOrbWords == 4, "four words a row");
  return _mm512_add_epi64(
      _mm512_add_epi64(_mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w[0] + j), q[0])),
                       _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w[1] + j), q[1]))),
      _mm512_add_epi64(_mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w[2] + j), q[2])),
                       _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(w[3] + j), q[3]))));
}
#endif

// The exact nearest row of db to q by Hamming distance, ties to the smaller row (index -1 and
// distance -1 for an empty db).
struct BitsNeighbour {
  int64_t index = -1;
  int hamming = -1;
};
BitsNeighbour nearest_bits(const std::vector<OrbBits>& db, const OrbBits& q);

// BitsTable::match's answer: the nearest row and the least distance to a row of another label.
struct BitsMatch {
  int64_t index = -1;
  int hamming = -1;
  int other = -1;
};

// The same exact nearest row (ties to the smaller row) over rows stored word by word (word w of
// every row together), so a scan reads 8 rows a step: with AVX-512 VPOPCNTDQ compiled in
// (-march=native on such a CPU) 8 rows a vector instruction, else the scalar popcounts of
// nearest_bits. The runtime's keypoint labels (pipeline::Perceiver) scan the model's database so.
// With exact_matches, a query equal to a row (a training frame's own keypoint: the build labels
// its training frames through the same search) is answered from a hash of the rows, the first
// row of those bits, which is the scan's answer (distance 0, the smallest row).
class BitsTable {
 public:
  BitsTable() = default;
  explicit BitsTable(const std::vector<OrbBits>& rows, bool exact_matches = false);
  size_t size() const { return n_; }
  BitsNeighbour nearest(const OrbBits& q) const;
  // nearest(q) and, in the same scan, `other`: the least Hamming distance from q to a row whose
  // label (labels[row], one per row) is not the nearest row's, the runtime's match-ratio test
  // (model::Assignment::match_ratio); -1 when every row has that label, and when the nearest
  // row is at distance 0 (such a match passes the test whatever `other` is). Each vector lane
  // keeps its nearest row, that row's label, and its nearest row of another label: a new nearest
  // row of another label hands its old nearest down as that lane's "other".
  BitsMatch match(const OrbBits& q, const std::vector<int32_t>& labels) const;
  // "avx512-vpopcntdq" or "scalar": the scan this build runs.
  static const char* scan_kind();
  // Word w (0..3) of every row, rows ascending (the keypoint MST's scan reads them so too).
  const uint64_t* words(size_t w) const { return words_[w].data(); }

 private:
  struct Hash {
    size_t operator()(const OrbBits& b) const {
      return size_t((b[0] * 0x9E3779B97F4A7C15ull) ^ (b[1] * 0xC2B2AE3D27D4EB4Full) ^ (b[2] * 0x165667B19E3779F9ull) ^
                    (b[3] * 0x27D4EB2F165667C5ull));
    }
  };
  size_t n_ = 0;
  std::array<std::vector<uint64_t>, kOrbWords> words_;
  std::unordered_map<OrbBits, int64_t, Hash> first_row_;  // exact_matches: the first row of each distinct bits
};

// Mean BGR of the window x window square centred on each point, clipped at the frame border
// (the percepts' display colours).
std::vector<std::array<float, 3>> point_means(const cv::Mat& bgr8, const std::vector<float>& points, int window);

}  // namespace wmscene::features
