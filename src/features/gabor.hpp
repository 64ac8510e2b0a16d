// The Gabor filter bank of DESIGN.md. With gamma = 1 the complex filter
//   G(x, y) = exp(-(x^2 + y^2) / (2 sigma^2)) exp(i (2 pi x' / lambda + phi0))
// is separable: G = e^{i phi0} a(x) b(y) with a(x) = exp(-x^2/2s^2) exp(i 2pi x cos(theta)/lambda)
// and b(y) = exp(-y^2/2s^2) exp(i 2pi y sin(theta)/lambda). The real masks of phases phi0 and
// phi0 + pi/2 are Re(G) and Re(i G), so the magnitude sqrt(r0^2 + r1^2) = |a * b * g| does
// not depend on phi0.
#pragma once
#include <complex>
#include <vector>

#include <opencv2/core.hpp>

#include "features/params.hpp"

namespace wmscene::features {

struct GaborFilter {
  int index = 0;  // k in texture order (theta outer, lambda inner)
  double theta = 0, lambda = 0, sigma = 0, phi0 = 0;
  int radius = 0;
  std::vector<std::complex<double>> row;  // a(x), x = -radius..radius
  std::vector<std::complex<double>> col;  // b(y), y = -radius..radius
};

class GaborBank {
 public:
  explicit GaborBank(const GaborSet& set);
  const std::vector<GaborFilter>& filters() const { return filters_; }
  int size() const { return static_cast<int>(filters_.size()); }
  int max_radius() const;
  // The real 2-D mask of filter k with phase phi0 (which = 0) or phi0 + pi/2 (which = 1),
  // straight from the formula of DESIGN.md, CV_64F, (2r+1) x (2r+1), centre at (r, r).
  cv::Mat mask(int k, int which) const;
  // Approximate flops per pixel of the separable route (for GFLOP/s reports): complex row
  // pass on a real image (4 flops a tap) + complex column pass (8 flops a tap), per filter.
  double flops_per_pixel_separable() const;

 private:
  GaborSet set_;
  std::vector<GaborFilter> filters_;
};

// Reflect-101 index into [0, n) (OpenCV BORDER_REFLECT_101), valid for any offset.
inline int reflect101(int p, int n) {
  if (n == 1) return 0;
  while (p < 0 || p >= n) p = p < 0 ? -p : 2 * n - 2 - p;
  return p;
}

// Scalar reference: the complex response C_k(p) = sum_o a(x) b(y) g(p + o) of filter k
// (without the e^{i phi0} factor) on a grey CV_64F image, in double; CV_64FC2 (re, im).
cv::Mat gabor_complex_response(const cv::Mat& grey, const GaborFilter& f);
// The two real mask responses of filter k (phases phi0 and phi0 + pi/2) from C_k.
void gabor_real_responses(const cv::Mat& complex_response, double phi0, cv::Mat& r0, cv::Mat& r1);

}  // namespace wmscene::features
