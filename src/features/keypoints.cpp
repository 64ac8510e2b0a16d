#include "features/keypoints.hpp"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#if defined(__AVX512F__) && defined(__AVX512VPOPCNTDQ__)
#include <immintrin.h>
#define WMSCENE_BITS_AVX512 1
#endif

#include "util/error.hpp"

namespace wmscene::features {

OrbBits bits_of_descriptor(const uint8_t* bytes) {
  OrbBits b{};
  for (int j = 0; j < FeatureParams::kOrbBits / 8; ++j)
    b[size_t(j / 8)] |= uint64_t(bytes[j]) << (8 * (j % 8));
  return b;
}

void append_bits_row(FeatureSet& set, const OrbBits& bits) {
  for (size_t w = 0; w < size_t(kOrbWords); ++w)
    for (uint64_t v = bits[w]; v != 0; v &= v - 1) {  // set bits, ascending
      set.hist_indices.push_back(static_cast<int32_t>(64 * w) + __builtin_ctzll(v));
      set.hist_counts.push_back(1);
    }
  set.hist_indptr.push_back(static_cast<int64_t>(set.hist_indices.size()));
}

FeatureSet keypoint_set(const std::vector<OrbBits>& rows) {
  FeatureSet set;
  set.hist_bins = FeatureParams::kOrbBits;
  set.texture_dims = 0;
  set.window_pixels = FeatureParams::kOrbBits;
  size_t ones = 0;
  for (const auto& r : rows)
    for (uint64_t w : r) ones += size_t(__builtin_popcountll(w));
  set.hist_indptr.resize(rows.size() + 1);
  set.hist_indices.resize(ones);
  set.hist_counts.assign(ones, 1);
  size_t k = 0;
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t w = 0; w < size_t(kOrbWords); ++w)
      for (uint64_t v = rows[r][w]; v != 0; v &= v - 1)  // set bits, ascending
        set.hist_indices[k++] = static_cast<int32_t>(64 * w) + __builtin_ctzll(v);
    set.hist_indptr[r + 1] = static_cast<int64_t>(k);
  }
  return set;
}

std::vector<uint64_t> bits_to_words(const std::vector<OrbBits>& rows) {
  std::vector<uint64_t> words;
  words.reserve(rows.size() * kOrbWords);
  for (const auto& r : rows) words.insert(words.end(), r.begin(), r.end());
  return words;
}

std::vector<OrbBits> words_to_bits(const std::vector<uint64_t>& words, const std::string& where) {
  if (words.size() % kOrbWords != 0)
    throw util::InputError(where + ": " + std::to_string(words.size()) + " words, not " + std::to_string(kOrbWords) +
                           " a keypoint row");
  std::vector<OrbBits> rows(words.size() / kOrbWords);
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t w = 0; w < size_t(kOrbWords); ++w) rows[r][w] = words[r * kOrbWords + w];
  return rows;
}

FrameFeatures extract_keypoints(const cv::Mat& bgr8, const FeatureParams& params) {
  util::require(params.keypoint_units(), "extract_keypoints", "needs --units orb");
  util::require(bgr8.type() == CV_8UC3 && !bgr8.empty(), "extract_keypoints", "needs a non-empty 8-bit BGR frame");
  FrameFeatures f;
  f.params = params;
  f.grid.cols = bgr8.cols;
  f.grid.rows = bgr8.rows;
  f.grid.window = 1;
  f.grid.shift = 1;
  f.set.hist_bins = params.hist_bins();
  f.set.texture_dims = 0;
  f.set.window_pixels = params.window_pixels();
  cv::Mat grey, desc;
  cv::cvtColor(bgr8, grey, cv::COLOR_BGR2GRAY);
  double sx = 1.0, sy = 1.0;  // detection pixels per frame pixel
  const int side = std::max(grey.cols, grey.rows);
  if (params.keypoint_side > 0 && side > params.keypoint_side) {
    const double scale = double(params.keypoint_side) / double(side);
    const cv::Size to(std::max(1, int(std::lround(grey.cols * scale))), std::max(1, int(std::lround(grey.rows * scale))));
    sx = double(to.width) / grey.cols;
    sy = double(to.height) / grey.rows;
    cv::Mat small;
    cv::resize(grey, small, to, 0, 0, cv::INTER_AREA);
    grey = small;
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::ORB::create(params.keypoints, float(params.orb_scale), params.orb_levels, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, params.fast_threshold)
      ->detectAndCompute(grey, cv::noArray(), keypoints, desc);
  if (desc.empty()) return f;  // no keypoint (a flat or tiny frame)
  util::require(desc.type() == CV_8U && desc.cols == FeatureParams::kOrbBits / 8 &&
                    desc.rows == static_cast<int>(keypoints.size()),
                "extract_keypoints", "cv::ORB returned descriptors of an unexpected shape");
  for (int i = 0; i < desc.rows; ++i) {
    append_bits_row(f.set, bits_of_descriptor(desc.ptr<uint8_t>(i)));
    const cv::Point2f pt = keypoints[size_t(i)].pt;
    if (sx == 1.0 && sy == 1.0) {
      f.points.push_back(pt.x);
      f.points.push_back(pt.y);
    } else {  // back to the frame's pixels (pixel centres: (x + 0.5) / s - 0.5)
      f.points.push_back(float((pt.x + 0.5) / sx - 0.5));
      f.points.push_back(float((pt.y + 0.5) / sy - 0.5));
    }
  }
  return f;
}

std::vector<OrbBits> pack_bits(const FeatureSet& set, const std::string& where) {
  if (set.hist_bins != FeatureParams::kOrbBits || set.texture_dims != 0 || set.window_pixels != FeatureParams::kOrbBits)
    throw util::InputError(where + ": not keypoint rows (256 bins, no texture, counts of 1 over 256 expected)");
  std::vector<OrbBits> out(set.rows(), OrbBits{});
  for (size_t r = 0; r < set.rows(); ++r)
    for (auto k = set.hist_indptr[r]; k < set.hist_indptr[r + 1]; ++k) {
      const auto b = set.hist_indices[size_t(k)];
      if (b < 0 || b >= FeatureParams::kOrbBits || set.hist_counts[size_t(k)] != 1)
        throw util::InputError(where + ": row " + std::to_string(r) + " is not a keypoint descriptor (a bin out of 0..255 or a count other than 1)");
      out[r][size_t(b / 64)] |= uint64_t(1) << (b % 64);
    }
  return out;
}

BitsNeighbour nearest_bits(const std::vector<OrbBits>& db, const OrbBits& q) {
  BitsNeighbour best;
  for (size_t r = 0; r < db.size(); ++r) {
    const int h = hamming(db[r], q);
    if (best.index < 0 || h < best.hamming) best = {static_cast<int64_t>(r), h};
  }
  return best;
}

BitsTable::BitsTable(const std::vector<OrbBits>& rows, bool exact_matches) : n_(rows.size()) {
  for (size_t w = 0; w < words_.size(); ++w) {
    words_[w].resize(n_);
    for (size_t r = 0; r < n_; ++r) words_[w][r] = rows[r][w];
  }
  if (exact_matches) {
    first_row_.reserve(n_);
    for (size_t r = 0; r < n_; ++r) first_row_.emplace(rows[r], static_cast<int64_t>(r));  // keeps the first
  }
}

const char* BitsTable::scan_kind() {
#ifdef WMSCENE_BITS_AVX512
  return "avx512-vpopcntdq";
#else
  return "scalar";
#endif
}

namespace {
// Row r's Hamming distance to q, the rows stored word by word.
inline int row_hamming(const uint64_t* const w[kOrbWords], size_t r, const OrbBits& q) {
  return __builtin_popcountll(w[0][r] ^ q[0]) + __builtin_popcountll(w[1][r] ^ q[1]) +
         __builtin_popcountll(w[2][r] ^ q[2]) + __builtin_popcountll(w[3][r] ^ q[3]);
}
#ifdef WMSCENE_BITS_AVX512
// q's words, each broadcast over a vector's 8 lanes (hamming8's query).
struct QueryWords {
  __m512i v[kOrbWords];
};
inline QueryWords broadcast_words(const OrbBits& q) {
  return {{_mm512_set1_epi64(int64_t(q[0])), _mm512_set1_epi64(int64_t(q[1])), _mm512_set1_epi64(int64_t(q[2])),
           _mm512_set1_epi64(int64_t(q[3]))}};
}
#endif
}  // namespace

BitsNeighbour BitsTable::nearest(const OrbBits& q) const {
  static_assert(kOrbWords == 4, "the scan reads four words a row");
  BitsNeighbour best;
  if (!first_row_.empty())
    if (const auto it = first_row_.find(q); it != first_row_.end()) return {it->second, 0};
  size_t r = 0;
  const uint64_t* const w[kOrbWords] = {words_[0].data(), words_[1].data(), words_[2].data(), words_[3].data()};
#ifdef WMSCENE_BITS_AVX512
  if (n_ >= 8) {
    const auto qv = broadcast_words(q);
    __m512i lane_best = _mm512_set1_epi64(std::numeric_limits<int64_t>::max());
    __m512i lane_row = _mm512_setzero_si512();
    __m512i row = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
    const __m512i eight = _mm512_set1_epi64(8);
    for (; r + 8 <= n_; r += 8) {
      const __m512i d = hamming8(w, r, qv.v);
      // Strictly less: each lane keeps the first (smallest) row of its least distance.
      const __mmask8 less = _mm512_cmplt_epi64_mask(d, lane_best);
      lane_best = _mm512_mask_mov_epi64(lane_best, less, d);
      lane_row = _mm512_mask_mov_epi64(lane_row, less, row);
      row = _mm512_add_epi64(row, eight);
    }
    alignas(64) int64_t lb[8], lr[8];
    _mm512_store_si512(lb, lane_best);
    _mm512_store_si512(lr, lane_row);
    for (int l = 0; l < 8; ++l)
      if (best.index < 0 || lb[l] < best.hamming || (lb[l] == best.hamming && lr[l] < best.index))
        best = {lr[l], static_cast<int>(lb[l])};
  }
#endif
  for (; r < n_; ++r) {  // every row of the scalar build, the tail of the vector one (larger rows)
    const int h = row_hamming(w, r, q);
    if (best.index < 0 || h < best.hamming) best = {static_cast<int64_t>(r), h};
  }
  return best;
}

BitsMatch BitsTable::match(const OrbBits& q, const std::vector<int32_t>& labels) const {
  util::require(labels.size() == n_, "BitsTable::match", "needs one label per row");
  if (!first_row_.empty())
    if (const auto it = first_row_.find(q); it != first_row_.end()) return {it->second, 0, -1};
  constexpr int kNone = std::numeric_limits<int>::max();
  // The scan's state: the nearest row (index, hamming, label) and the least distance to a row
  // of another label than that one's.
  int64_t index = -1;
  int hamming = kNone, other = kNone;
  int32_t label = 0;
  size_t r = 0;
  const uint64_t* const w[kOrbWords] = {words_[0].data(), words_[1].data(), words_[2].data(), words_[3].data()};
#ifdef WMSCENE_BITS_AVX512
  if (n_ >= 8) {
    const auto qv = broadcast_words(q);
    const __m512i none = _mm512_set1_epi64(std::numeric_limits<int64_t>::max());
    __m512i lane_best = none, lane_other = none;
    __m512i lane_row = _mm512_setzero_si512();
    __m512i lane_label = _mm512_set1_epi64(std::numeric_limits<int64_t>::min());  // no label yet
    __m512i row = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
    const __m512i eight = _mm512_set1_epi64(8);
    for (; r + 8 <= n_; r += 8) {
      const __m512i d = hamming8(w, r, qv.v);
      const __m512i l =
          _mm512_maskz_cvtepi32_epi64(0xFF, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(labels.data() + r)));
      const __mmask8 less = _mm512_cmplt_epi64_mask(d, lane_best);  // strictly: the first row of a distance
      const __mmask8 foreign = _mm512_cmpneq_epi64_mask(l, lane_label);
      // A nearer row of another label: the old nearest becomes the lane's other. A row of another
      // label that is not nearer: a candidate for the other.
      lane_other = _mm512_mask_mov_epi64(lane_other, less & foreign, lane_best);
      lane_other = _mm512_mask_min_epi64(lane_other, static_cast<__mmask8>(~less & foreign), lane_other, d);
      lane_best = _mm512_mask_mov_epi64(lane_best, less, d);
      lane_row = _mm512_mask_mov_epi64(lane_row, less, row);
      lane_label = _mm512_mask_mov_epi64(lane_label, less, l);
      row = _mm512_add_epi64(row, eight);
    }
    alignas(64) int64_t lb[8], lr[8], ll[8], lo[8];
    _mm512_store_si512(lb, lane_best);
    _mm512_store_si512(lr, lane_row);
    _mm512_store_si512(ll, lane_label);
    _mm512_store_si512(lo, lane_other);
    int best_lane = 0;
    for (int k = 1; k < 8; ++k)
      if (lb[k] < lb[best_lane] || (lb[k] == lb[best_lane] && lr[k] < lr[best_lane])) best_lane = k;
    index = lr[best_lane];
    hamming = static_cast<int>(lb[best_lane]);
    label = static_cast<int32_t>(ll[best_lane]);
    // Another lane's nearest row is of another label, or its other is the least of the rest.
    for (int k = 0; k < 8; ++k) {
      const int64_t o = ll[k] == label ? lo[k] : lb[k];
      if (o < other) other = static_cast<int>(o);
    }
  }
#endif
  for (; r < n_; ++r) {  // every row of the scalar build, the tail of the vector one (larger rows)
    const int h = row_hamming(w, r, q);
    const bool less = h < hamming, foreign = index < 0 || labels[r] != label;
    if (less && foreign) other = hamming;
    else if (!less && foreign) other = std::min(other, h);
    if (less) index = static_cast<int64_t>(r), hamming = h, label = labels[r];
  }
  if (index < 0) return {};
  return {index, hamming, hamming == 0 || other == kNone ? -1 : other};
}

std::vector<std::array<float, 3>> point_means(const cv::Mat& bgr8, const std::vector<float>& points, int window) {
  util::require(points.size() % 2 == 0, "point_means", "points come as x, y pairs");
  cv::Mat integral;
  cv::integral(bgr8, integral, CV_64F);
  std::vector<std::array<float, 3>> out;
  const int half = std::max(0, window / 2);
  for (size_t i = 0; i + 1 < points.size(); i += 2) {
    const int cx = static_cast<int>(points[i]), cy = static_cast<int>(points[i + 1]);
    const int x0 = std::clamp(cx - half, 0, bgr8.cols - 1), y0 = std::clamp(cy - half, 0, bgr8.rows - 1);
    const int x1 = std::clamp(cx + half + 1, x0 + 1, bgr8.cols), y1 = std::clamp(cy + half + 1, y0 + 1, bgr8.rows);
    const cv::Vec3d s = integral.at<cv::Vec3d>(y1, x1) - integral.at<cv::Vec3d>(y0, x1) -
                        integral.at<cv::Vec3d>(y1, x0) + integral.at<cv::Vec3d>(y0, x0);
    const double area = double(x1 - x0) * double(y1 - y0);
    out.push_back({static_cast<float>(s[0] / area), static_cast<float>(s[1] / area), static_cast<float>(s[2] / area)});
  }
  return out;
}

}  // namespace wmscene::features
