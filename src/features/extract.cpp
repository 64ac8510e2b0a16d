#include "features/extract.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "features/gabor.hpp"
#include "features/gradient.hpp"
#include "features/hsv.hpp"
#include "features/segment.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"

namespace wmscene::features {

cv::Mat to_bgr8(const cv::Mat& frame, const std::string& what) {
  if (frame.empty()) throw util::InputError(what + ": empty image");
  cv::Mat src = frame;
  if (frame.depth() == CV_16U) frame.convertTo(src, CV_8U, 1.0 / 257.0);
  else if (frame.depth() != CV_8U)
    throw util::InputError(what + ": unsupported pixel depth (expected 8 or 16 bits per channel)");
  cv::Mat out;
  switch (src.channels()) {
    case 1: cv::cvtColor(src, out, cv::COLOR_GRAY2BGR); break;
    case 3: out = src; break;
    case 4: cv::cvtColor(src, out, cv::COLOR_BGRA2BGR); break;
    default: throw util::InputError(what + ": unsupported channel count " + std::to_string(src.channels()));
  }
  if (!out.isContinuous()) out = out.clone();
  return out;
}

namespace {
// Local (spatially varying) normalisation, docs/features.md: each channel value times the
// gain 128 count / max(box, count), box that channel's sum over the square of radius r around
// the pixel (clipped at the frame's edges) and count its pixels, rounded half up (std::round
// for these non-negative values; floor(x + 0.5) vectorises). The box sums are exact integers
// (column sums over the rows of the square, then their prefix sums along the row); the gains
// and products are in double.
cv::Mat normalise_colour_local(const cv::Mat& bgr8) {
  const int r = local_norm_radius(bgr8.rows, bgr8.cols);
  const int W = bgr8.cols, H = bgr8.rows, n = 3 * W;
  std::vector<int32_t> column(n, 0);     // sums over the rows [top, bottom) of the square
  std::vector<int32_t> prefix(n + 3, 0);  // prefix[3 x + c]: column sums of the pixels before x
  std::vector<double> gain(n);
  cv::Mat out(bgr8.size(), CV_8UC3);
  int top = 0, bottom = 0;
  for (int y = 0; y < H; ++y) {
    const int y0 = std::max(0, y - r), y1 = std::min(H, y + r + 1);
    for (; bottom < y1; ++bottom) {
      const uint8_t* s = bgr8.ptr<uint8_t>(bottom);
      for (int i = 0; i < n; ++i) column[i] += s[i];
    }
    for (; top < y0; ++top) {
      const uint8_t* s = bgr8.ptr<uint8_t>(top);
      for (int i = 0; i < n; ++i) column[i] -= s[i];
    }
    int32_t sb = 0, sg = 0, sr = 0;  // the running sums in registers (a loop over prefix itself stalls)
    for (int x = 0; x < W; ++x) {
      prefix[3 * x + 3] = sb += column[3 * x];
      prefix[3 * x + 4] = sg += column[3 * x + 1];
      prefix[3 * x + 5] = sr += column[3 * x + 2];
    }
    const double rows = y1 - y0;
    auto gain_of = [](double box, double count) { return 128.0 * count / std::max(box, count); };
    auto edge = [&](int x) {  // a pixel whose square is clipped on the left or the right
      const int x0 = std::max(0, x - r), x1 = std::min(W, x + r + 1);
      const double count = rows * (x1 - x0);
      for (int c = 0; c < 3; ++c)
        gain[3 * x + c] = gain_of(prefix[3 * x1 + c] - prefix[3 * x0 + c], count);
    };
    const int inner0 = std::min(W, r), inner1 = std::max(inner0, W - r - 1);  // x - r >= 0, x + r + 1 <= W
    for (int x = 0; x < inner0; ++x) edge(x);
    const double count = rows * (2 * r + 1);
    const int32_t* hi = prefix.data() + 3 * (r + 1) + 3 * inner0;  // hi[j] - lo[j]: the box of 3 inner0 + j
    const int32_t* lo = prefix.data() + 3 * (inner0 - r);
    double* g = gain.data() + 3 * inner0;
    for (int j = 0; j < 3 * (inner1 - inner0); ++j) g[j] = gain_of(hi[j] - lo[j], count);
    for (int x = inner1; x < W; ++x) edge(x);
    const uint8_t* s = bgr8.ptr<uint8_t>(y);
    uint8_t* d = out.ptr<uint8_t>(y);
    for (int i = 0; i < n; ++i) d[i] = static_cast<uint8_t>(std::min(255.0, std::floor(s[i] * gain[i] + 0.5)));
  }
  return out;
}
}  // namespace

int local_norm_radius(int rows, int cols) {
  return std::max(1, static_cast<int>(std::lround(kLocalNormRadius * std::min(rows, cols))));
}

cv::Mat normalise_colour(const cv::Mat& bgr8, const FeatureParams& p) {
  if (p.colour_norm == "none") return bgr8;
  if (p.colour_norm == "local") return normalise_colour_local(bgr8);
  const cv::Scalar mean = cv::mean(bgr8);
  uint8_t lut[3][256];
  for (int c = 0; c < 3; ++c) {
    const double scale = 128.0 / std::max(mean[c], 1.0);
    for (int v = 0; v < 256; ++v) lut[c][v] = static_cast<uint8_t>(std::min(255.0, std::round(v * scale)));
  }
  cv::Mat out(bgr8.size(), CV_8UC3);
  for (int y = 0; y < bgr8.rows; ++y) {
    const uint8_t* s = bgr8.ptr<uint8_t>(y);
    uint8_t* d = out.ptr<uint8_t>(y);
    for (int x = 0; x < 3 * bgr8.cols; x += 3) {
      d[x] = lut[0][s[x]];
      d[x + 1] = lut[1][s[x + 1]];
      d[x + 2] = lut[2][s[x + 2]];
    }
  }
  return out;
}

void hsv_bins_and_grey(const cv::Mat& bgr, const FeatureParams& p, cv::Mat& bins, cv::Mat& grey) {
  bins.create(bgr.size(), CV_16U);
  grey.create(bgr.size(), CV_64F);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* px = bgr.ptr<uint8_t>(y);
    auto* b = bins.ptr<uint16_t>(y);
    auto* g = grey.ptr<double>(y);
    for (int x = 0; x < bgr.cols; ++x, px += 3) {
      b[x] = static_cast<uint16_t>(hsv_bin(px[0], px[1], px[2], p.h_bins, p.s_bins, p.v_bins, p.achromatic));
      g[x] = grey_value(px[0], px[1], px[2]);
    }
  }
}

void apportion(const uint64_t* counts, size_t n, uint64_t target, uint64_t* out) {
  uint64_t total = 0;
  for (size_t i = 0; i < n; ++i) total += counts[i];
  util::require(total > 0, "apportion", "needs a positive total");
  uint64_t sum = 0;
  std::vector<std::pair<uint64_t, size_t>> rem(n);  // (total - remainder, i): ascending = largest remainder first
  for (size_t i = 0; i < n; ++i) {
    const uint64_t scaled = counts[i] * target;
    out[i] = scaled / total;
    sum += out[i];
    rem[i] = {total - scaled % total, i};
  }
  std::sort(rem.begin(), rem.end());
  for (size_t i = 0; sum < target; ++i, ++sum) ++out[rem[i].second];
}

void rescale_counts(uint16_t* counts, size_t n, int target) {
  uint64_t pixels = 0;
  for (size_t i = 0; i < n; ++i) pixels += counts[i];
  if (pixels == static_cast<uint64_t>(target) || pixels == 0) return;
  // Every bin keeps >= 1 since pixels <= target.
  std::vector<uint64_t> in(counts, counts + n), out(n);
  apportion(in.data(), n, static_cast<uint64_t>(target), out.data());
  for (size_t i = 0; i < n; ++i) counts[i] = static_cast<uint16_t>(out[i]);
}

FrameFeatures extract_scalar(const cv::Mat& frame, const FeatureParams& params) {
  params.Check();
  util::require(!params.keypoint_units(), "extract_scalar", "describes windows; keypoint units are features::extract_keypoints'");
  const cv::Mat bgr = normalise_colour(to_bgr8(frame, "frame"), params);
  FrameFeatures out;
  out.params = params;
  out.grid = WindowGrid::of(bgr.cols, bgr.rows, params);
  const WindowGrid& grid = out.grid;
  const int n = params.window, nwin = grid.count();
  FeatureSet& fs = out.set;
  fs.hist_bins = params.hist_bins();
  fs.texture_dims = params.gabor_dims();  // the gradient block is appended at the end
  fs.window_pixels = n * n;

  cv::Mat bins, grey;
  hsv_bins_and_grey(bgr, params, bins, grey);

  // Segment-aware windows: each window keeps the pixels of its centre's segment (the offsets
  // into the frame, per window); every pixel otherwise.
  const bool masked = params.segments != "none";
  std::vector<std::vector<int32_t>> kept;
  cv::Mat labels;
  if (masked) {
    labels = segment_graph(bgr, params.segment);
    kept.resize(static_cast<size_t>(nwin));
    for (int w = 0; w < nwin; ++w) {
      const int x0 = grid.x(w), y0 = grid.y(w);
      const int32_t centre = labels.at<int32_t>(y0 + n / 2, x0 + n / 2);
      for (int y = y0; y < y0 + n; ++y) {
        const auto* row = labels.ptr<int32_t>(y);
        for (int x = x0; x < x0 + n; ++x)
          if (row[x] == centre) kept[static_cast<size_t>(w)].push_back(y * bgr.cols + x);
      }
    }
  }

  // Colour: dense counts + list of touched bins per window.
  std::vector<uint16_t> count(static_cast<size_t>(fs.hist_bins), 0);
  std::vector<int32_t> touched;
  fs.hist_indptr.reserve(static_cast<size_t>(nwin) + 1);
  const auto* bin_at = bins.ptr<uint16_t>(0);
  for (int w = 0; w < nwin; ++w) {
    touched.clear();
    if (masked) {
      for (int32_t at : kept[static_cast<size_t>(w)])
        if (count[bin_at[at]]++ == 0) touched.push_back(bin_at[at]);
    } else {
      for (int dy = 0; dy < n; ++dy) {
        const uint16_t* row = bins.ptr<uint16_t>(grid.y(w) + dy) + grid.x(w);
        for (int dx = 0; dx < n; ++dx)
          if (count[row[dx]]++ == 0) touched.push_back(row[dx]);
      }
    }
    std::sort(touched.begin(), touched.end());
    const size_t first = fs.hist_counts.size();
    for (int32_t b : touched) {
      fs.hist_indices.push_back(b);
      fs.hist_counts.push_back(count[b]);
      count[b] = 0;
    }
    if (masked) rescale_counts(fs.hist_counts.data() + first, touched.size(), n * n);
    fs.hist_indptr.push_back(static_cast<int64_t>(fs.hist_indices.size()));
  }

  // Texture: |C_k| per pixel, mean per window through an integral image, then normalised.
  const int t = fs.texture_dims;
  fs.texture.assign(static_cast<size_t>(nwin) * t, 0.0f);
  if (t > 0) {
    GaborBank bank(params.gabor());
    std::vector<double> tex(static_cast<size_t>(nwin) * t, 0.0);
    cv::Mat mag(grey.size(), CV_64F), integral;
    for (const GaborFilter& f : bank.filters()) {
      const cv::Mat c = gabor_complex_response(grey, f);
      for (int y = 0; y < c.rows; ++y)
        for (int x = 0; x < c.cols; ++x) {
          const cv::Vec2d v = c.at<cv::Vec2d>(y, x);
          mag.at<double>(y, x) = std::sqrt(v[0] * v[0] + v[1] * v[1]);
        }
      if (masked) {  // mean over the kept pixels
        const auto* m = mag.ptr<double>(0);
        for (int w = 0; w < nwin; ++w) {
          double sum = 0;
          for (int32_t at : kept[static_cast<size_t>(w)]) sum += m[at];
          tex[static_cast<size_t>(w) * t + f.index] = sum / static_cast<double>(kept[static_cast<size_t>(w)].size());
        }
        continue;
      }
      cv::integral(mag, integral, CV_64F);
      for (int w = 0; w < nwin; ++w) {
        const int x0 = grid.x(w), y0 = grid.y(w);
        const double s = integral.at<double>(y0 + n, x0 + n) - integral.at<double>(y0, x0 + n) -
                         integral.at<double>(y0 + n, x0) + integral.at<double>(y0, x0);
        tex[static_cast<size_t>(w) * t + f.index] = s / (n * n);
      }
    }
    for (int w = 0; w < nwin; ++w) {
      double sum = 0;
      for (int k = 0; k < t; ++k) sum += tex[static_cast<size_t>(w) * t + k];
      for (int k = 0; k < t; ++k) {
        const double v = tex[static_cast<size_t>(w) * t + k];
        fs.texture[static_cast<size_t>(w) * t + k] = static_cast<float>(sum > 0 ? v / sum : v);
      }
    }
  }
  append_gradient(out, grey);  // the grey image the Gabor filters saw
  if (masked && params.segment.pool == "segment") pool_segments(out, labels);
  return out;
}

DeviceSpec DeviceSpec::parse(const std::string& text) {
  DeviceSpec d;
  if (text == "auto") d.kind = Kind::Auto;
  else if (text == "scalar") d.kind = Kind::Scalar;
  else if (text == "opencl") d.kind = Kind::OpenCL;
  else if (text.rfind("opencl:", 0) == 0) {
    d.kind = Kind::OpenCL;
    const std::string num = text.substr(7);
    if (num.empty() || num.find_first_not_of("0123456789") != std::string::npos || num.size() > 4)
      throw util::InputError("--device: '" + text + "' has no device number after opencl:");
    d.index = std::stoi(num);
  } else {
    throw util::InputError("--device: '" + text + "' is not one of auto, opencl, opencl:N, scalar");
  }
  return d;
}

std::string DeviceSpec::str() const {
  switch (kind) {
    case Kind::Auto: return "auto";
    case Kind::Scalar: return "scalar";
    case Kind::OpenCL: return index < 0 ? "opencl" : "opencl:" + std::to_string(index);
  }
  return "?";
}

}  // namespace wmscene::features
