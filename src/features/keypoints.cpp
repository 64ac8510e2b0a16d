#include "features/keypoints.hpp"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <string>

#include "util/error.hpp"

namespace wmscene::features {

OrbBits bits_of_descriptor(const uint8_t* bytes) {
  OrbBits b{};
  for (int j = 0; j < FeatureParams::kOrbBits / 8; ++j)
    b[size_t(j / 8)] |= uint64_t(bytes[j]) << (8 * (j % 8));
  return b;
}

void append_bits_row(FeatureSet& set, const OrbBits& bits) {
  for (int b = 0; b < FeatureParams::kOrbBits; ++b)
    if ((bits[size_t(b / 64)] >> (b % 64)) & 1u) {
      set.hist_indices.push_back(b);
      set.hist_counts.push_back(1);
    }
  set.hist_indptr.push_back(static_cast<int64_t>(set.hist_indices.size()));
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
  std::vector<cv::KeyPoint> keypoints;
  cv::ORB::create(params.keypoints)->detectAndCompute(grey, cv::noArray(), keypoints, desc);
  if (desc.empty()) return f;  // no keypoint (a flat or tiny frame)
  util::require(desc.type() == CV_8U && desc.cols == FeatureParams::kOrbBits / 8 &&
                    desc.rows == static_cast<int>(keypoints.size()),
                "extract_keypoints", "cv::ORB returned descriptors of an unexpected shape");
  for (int i = 0; i < desc.rows; ++i) {
    append_bits_row(f.set, bits_of_descriptor(desc.ptr<uint8_t>(i)));
    f.points.push_back(keypoints[size_t(i)].pt.x);
    f.points.push_back(keypoints[size_t(i)].pt.y);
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
