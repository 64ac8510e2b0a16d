#include "features/gabor.hpp"

#include <cmath>

namespace wmscene::features {

GaborBank::GaborBank(const GaborSet& set) : set_(set) {
  int k = 0;
  for (double theta : set.thetas) {
    for (size_t l = 0; l < set.lambdas.size(); ++l) {
      GaborFilter f;
      f.index = k++;
      f.theta = theta;
      f.lambda = set.lambdas[l];
      f.sigma = set.sigma(static_cast<int>(l));
      f.phi0 = set.phi0;
      f.radius = set.radius(static_cast<int>(l));
      const double s2 = 2.0 * f.sigma * f.sigma;
      const double wx = 2.0 * M_PI * std::cos(theta) / f.lambda;
      const double wy = 2.0 * M_PI * std::sin(theta) / f.lambda;
      for (int x = -f.radius; x <= f.radius; ++x) {
        const double env = std::exp(-double(x) * x / s2);
        f.row.push_back(env * std::polar(1.0, wx * x));
        f.col.push_back(env * std::polar(1.0, wy * x));
      }
      filters_.push_back(std::move(f));
    }
  }
}

int GaborBank::max_radius() const {
  int r = 0;
  for (const auto& f : filters_) r = std::max(r, f.radius);
  return r;
}

cv::Mat GaborBank::mask(int k, int which) const {
  const GaborFilter& f = filters_.at(static_cast<size_t>(k));
  const int r = f.radius;
  const double phi = f.phi0 + (which ? M_PI / 2 : 0.0);
  cv::Mat m(2 * r + 1, 2 * r + 1, CV_64F);
  const double c = std::cos(f.theta), s = std::sin(f.theta);
  for (int y = -r; y <= r; ++y)
    for (int x = -r; x <= r; ++x) {
      const double xp = x * c + y * s, yp = -x * s + y * c;
      m.at<double>(y + r, x + r) = std::exp(-(xp * xp + yp * yp) / (2 * f.sigma * f.sigma)) *
                                   std::cos(2 * M_PI * xp / f.lambda + phi);
    }
  return m;
}

double GaborBank::flops_per_pixel_separable() const {
  double flops = 0;
  for (const auto& f : filters_) flops += 12.0 * (2 * f.radius + 1);
  return flops;
}

cv::Mat gabor_complex_response(const cv::Mat& grey, const GaborFilter& f) {
  CV_Assert(grey.type() == CV_64F);
  const int w = grey.cols, h = grey.rows, r = f.radius;
  // Row pass over every row (the column pass reflects rows itself).
  std::vector<std::complex<double>> rows(static_cast<size_t>(w) * h);
  std::vector<int> xs(static_cast<size_t>(w + 2 * r));
  for (int x = -r; x < w + r; ++x) xs[x + r] = reflect101(x, w);
  for (int y = 0; y < h; ++y) {
    const double* g = grey.ptr<double>(y);
    for (int x = 0; x < w; ++x) {
      std::complex<double> acc = 0;
      for (int t = -r; t <= r; ++t) acc += f.row[t + r] * g[xs[x + t + r]];
      rows[static_cast<size_t>(y) * w + x] = acc;
    }
  }
  cv::Mat out(h, w, CV_64FC2);
  for (int y = 0; y < h; ++y) {
    auto* o = out.ptr<cv::Vec2d>(y);
    for (int x = 0; x < w; ++x) {
      std::complex<double> acc = 0;
      for (int t = -r; t <= r; ++t) acc += f.col[t + r] * rows[static_cast<size_t>(reflect101(y + t, h)) * w + x];
      o[x] = cv::Vec2d(acc.real(), acc.imag());
    }
  }
  return out;
}

void gabor_real_responses(const cv::Mat& c, double phi0, cv::Mat& r0, cv::Mat& r1) {
  r0.create(c.size(), CV_64F);
  r1.create(c.size(), CV_64F);
  const std::complex<double> e0 = std::polar(1.0, phi0), e1 = std::polar(1.0, phi0 + M_PI / 2);
  for (int y = 0; y < c.rows; ++y)
    for (int x = 0; x < c.cols; ++x) {
      const cv::Vec2d v = c.at<cv::Vec2d>(y, x);
      const std::complex<double> z(v[0], v[1]);
      r0.at<double>(y, x) = (e0 * z).real();
      r1.at<double>(y, x) = (e1 * z).real();
    }
}

}  // namespace wmscene::features
