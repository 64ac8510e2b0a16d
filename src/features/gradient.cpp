#include "features/gradient.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "features/hsv.hpp"
#include "util/error.hpp"

namespace wmscene::features {

namespace {

// The clipped patch of window w and its cell boundaries along one axis.
struct Span {
  int lo = 0, hi = 0;  // [lo, hi) in pixels
};

Span clipped(int window_origin, int window, int patch, int limit) {
  const int lo = window_origin + window / 2 - patch / 2;
  return {std::max(lo, 0), std::min(lo + patch, limit)};
}

int cell_edge(const Span& s, int i, int cells) { return s.lo + i * (s.hi - s.lo) / cells; }

int patch_side(const GradientParams& p, int window) { return p.patch == 0 ? window : p.patch; }

}  // namespace

cv::Mat grey_of(const cv::Mat& bgr8) {
  cv::Mat grey(bgr8.size(), CV_64F);
  for (int y = 0; y < bgr8.rows; ++y) {
    const uint8_t* px = bgr8.ptr<uint8_t>(y);
    auto* g = grey.ptr<double>(y);
    for (int x = 0; x < bgr8.cols; ++x, px += 3) g[x] = grey_value(px[0], px[1], px[2]);
  }
  return grey;
}

std::vector<cv::Mat> gradient_planes(const cv::Mat& grey, int bins) {
  util::require(grey.type() == CV_64F && !grey.empty(), "gradient_planes", "needs a CV_64F grey image");
  const int w = grey.cols, h = grey.rows;
  std::vector<cv::Mat> planes(static_cast<size_t>(bins));
  for (auto& p : planes) p = cv::Mat::zeros(grey.size(), CV_64F);
  std::vector<double*> row(static_cast<size_t>(bins));
  for (int y = 0; y < h; ++y) {
    const double* g = grey.ptr<double>(y);
    const double* up = grey.ptr<double>(y == 0 ? std::min(1, h - 1) : y - 1);
    const double* down = grey.ptr<double>(y == h - 1 ? std::max(h - 2, 0) : y + 1);
    for (int b = 0; b < bins; ++b) row[static_cast<size_t>(b)] = planes[static_cast<size_t>(b)].ptr<double>(y);
    for (int x = 0; x < w; ++x) {
      const int xl = x == 0 ? std::min(1, w - 1) : x - 1, xr = x == w - 1 ? std::max(w - 2, 0) : x + 1;
      const double gx = (g[xr] - g[xl]) / 2, gy = (down[x] - up[x]) / 2;
      const double m = std::sqrt(gx * gx + gy * gy);
      if (m == 0) continue;
      double a = std::atan2(gy, gx);
      if (a < 0) a += M_PI;
      if (a >= M_PI) a -= M_PI;
      const double u = a * bins / M_PI - 0.5;
      const double fl = std::floor(u), f = u - fl;
      const int b0 = (static_cast<int>(fl) + bins) % bins, b1 = (b0 + 1) % bins;
      row[static_cast<size_t>(b0)][x] += m * (1 - f);
      row[static_cast<size_t>(b1)][x] += m * f;
    }
  }
  return planes;
}

void gradient_block(const cv::Mat& grey, const WindowGrid& grid, const GradientParams& p, int window, float* out,
                    int stride, int offset) {
  p.Check();
  util::require(p.kind == "hog", "gradient_block", "needs gradient kind hog");
  const int C = p.cells, B = p.bins, P = patch_side(p, window);
  const std::vector<cv::Mat> planes = gradient_planes(grey, B);
  std::vector<cv::Mat> integral(static_cast<size_t>(B));
  for (int b = 0; b < B; ++b) cv::integral(planes[static_cast<size_t>(b)], integral[static_cast<size_t>(b)], CV_64F);
  auto box = [&](int b, int x0, int y0, int x1, int y1) {
    const cv::Mat& I = integral[static_cast<size_t>(b)];
    return I.at<double>(y1, x1) - I.at<double>(y0, x1) - I.at<double>(y1, x0) + I.at<double>(y0, x0);
  };
  std::vector<double> v(static_cast<size_t>(C * C * B));
  for (int w = 0; w < grid.count(); ++w) {
    const Span sx = clipped(grid.x(w), window, P, grey.cols), sy = clipped(grid.y(w), window, P, grey.rows);
    double sum = 0;
    for (int cy = 0; cy < C; ++cy)
      for (int cx = 0; cx < C; ++cx)
        for (int b = 0; b < B; ++b) {
          const double s = box(b, cell_edge(sx, cx, C), cell_edge(sy, cy, C), cell_edge(sx, cx + 1, C), cell_edge(sy, cy + 1, C));
          v[static_cast<size_t>((cy * C + cx) * B + b)] = s;
          sum += s;
        }
    const double area = static_cast<double>(sx.hi - sx.lo) * (sy.hi - sy.lo);
    const double scale = p.weight / std::max(sum, p.floor * area);
    float* dst = out + static_cast<size_t>(w) * stride + offset;
    for (size_t k = 0; k < v.size(); ++k) dst[k] = static_cast<float>(std::max(v[k], 0.0) * scale);
  }
}

std::vector<double> gradient_reference(const cv::Mat& grey, const WindowGrid& grid, const GradientParams& p, int window,
                                       int w) {
  const int C = p.cells, B = p.bins, P = patch_side(p, window);
  const std::vector<cv::Mat> planes = gradient_planes(grey, B);
  const Span sx = clipped(grid.x(w), window, P, grey.cols), sy = clipped(grid.y(w), window, P, grey.rows);
  std::vector<double> v(static_cast<size_t>(C * C * B), 0.0);
  double sum = 0;
  for (int y = sy.lo; y < sy.hi; ++y)
    for (int x = sx.lo; x < sx.hi; ++x) {
      int cx = 0, cy = 0;
      while (cx + 1 < C && x >= cell_edge(sx, cx + 1, C)) ++cx;
      while (cy + 1 < C && y >= cell_edge(sy, cy + 1, C)) ++cy;
      for (int b = 0; b < B; ++b) {
        const double m = planes[static_cast<size_t>(b)].at<double>(y, x);
        v[static_cast<size_t>((cy * C + cx) * B + b)] += m;
        sum += m;
      }
    }
  const double area = static_cast<double>(sx.hi - sx.lo) * (sy.hi - sy.lo);
  for (double& x : v) x *= p.weight / std::max(sum, p.floor * area);
  return v;
}

void append_gradient(FrameFeatures& f, const cv::Mat& grey) {
  const FeatureParams& p = f.params;
  if (p.gradient.kind == "none") return;
  FeatureSet& s = f.set;
  const int g = p.gabor_dims(), t = p.texture_dims();
  util::require(s.texture_dims == g && s.rows() == static_cast<size_t>(f.grid.count()), "append_gradient",
                "needs the Gabor rows of one frame");
  std::vector<float> wide(s.rows() * static_cast<size_t>(t), 0.0f);
  for (size_t r = 0; r < s.rows(); ++r) std::copy_n(s.texture.data() + r * g, g, wide.data() + r * t);
  gradient_block(grey, f.grid, p.gradient, p.window, wide.data(), t, g);
  s.texture = std::move(wide);
  s.texture_dims = t;
}

}  // namespace wmscene::features
