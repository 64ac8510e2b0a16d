// Small plotting helpers for the reports: line plots, bar charts and histograms
// drawn with OpenCV into an image (axes, ticks, labels, title, legend), written as PNG.
// Header-only (util and OpenCV only); the benchmarks and the evaluate report use it.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.hpp"
#include "util/fs.hpp"

namespace wmscene::plot {

// One data series of a plot.
struct Series {
  std::string label;           // legend text (empty: not in the legend)
  std::vector<double> x, y;    // same length; x empty = 0, 1, 2, ...
  cv::Scalar colour{200, 80, 30};  // BGR
  bool bars = false;           // draw as vertical bars from 0 instead of a line
  int thickness = 2;           // line thickness in pixels
};

struct PlotOptions {
  int width = 480, height = 300;  // image size in pixels
  std::string title;              // above the axes
  std::string xlabel, ylabel;     // axis labels
  double xmin = NAN, xmax = NAN;  // axis range; NaN = from the data
  double ymin = NAN, ymax = NAN;
  bool legend = true;             // legend when labelled series exist
  bool legend_bottom = false;     // legend in the lower right corner instead of the upper right
  void Check() const {
    util::require(width >= 120 && width <= 4000, "plot width", "must be in 120..4000");
    util::require(height >= 90 && height <= 4000, "plot height", "must be in 90..4000");
  }
};

// A distinct colour per index (BGR), for several series.
inline cv::Scalar palette(size_t i) {
  static const cv::Scalar c[] = {{180, 100, 30}, {40, 120, 230}, {60, 160, 60}, {50, 50, 200},
                                 {160, 90, 150}, {60, 90, 140}, {190, 120, 220}, {120, 120, 120},
                                 {20, 190, 200}, {200, 190, 40}, {0, 0, 0}, {110, 200, 150}};
  return c[i % (sizeof c / sizeof c[0])];
}

// A display colour per percept label (BGR) that a person can tell from its neighbours: hues
// spaced by the golden angle, in three saturation / brightness levels, every one saturated; 0
// (unassigned) is the mid grey that no percept has.
inline cv::Scalar label_colour(int label) {
  if (label <= 0) return {128, 128, 128};
  const double hue = std::fmod(double(label - 1) * 0.6180339887498949, 1.0) * 180.0;  // OpenCV hue 0..180
  static const int sat[] = {230, 160, 255}, val[] = {235, 170, 120};
  const int level = ((label - 1) / 7) % 3;
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue, sat[level], val[level])), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return {double(c[0]), double(c[1]), double(c[2])};
}

namespace detail {
inline std::string tick_text(double v, double step) {
  char b[32];
  if (std::fabs(v) < step * 1e-6) v = 0;
  if (step >= 1 && std::fabs(v) < 1e6) std::snprintf(b, sizeof b, "%.0f", v);
  else if (step >= 0.1) std::snprintf(b, sizeof b, "%.1f", v);
  else if (step >= 0.01) std::snprintf(b, sizeof b, "%.2f", v);
  else std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}
// A "nice" tick step giving about n ticks over span.
inline double nice_step(double span, int n) {
  const double raw = span / std::max(1, n);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}
inline void text(cv::Mat& img, const std::string& s, cv::Point p, double scale = 0.4,
                 cv::Scalar colour = {0, 0, 0}, int align = -1) {  // align: -1 left, 0 centre, 1 right
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  if (align == 0) p.x -= sz.width / 2;
  if (align == 1) p.x -= sz.width;
  cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}
}  // namespace detail

// Line / bar plot of the series on common axes.
inline cv::Mat line_plot(const PlotOptions& o, const std::vector<Series>& series) {
  o.Check();
  double x0 = o.xmin, x1 = o.xmax, y0 = o.ymin, y1 = o.ymax;
  double dx0 = std::numeric_limits<double>::infinity(), dx1 = -dx0, dy0 = dx0, dy1 = -dx0;
  for (const auto& s : series) {
    util::require(s.x.empty() || s.x.size() == s.y.size(), "plot series '" + s.label + "'",
                  "x and y differ in length");
    for (size_t i = 0; i < s.y.size(); ++i) {
      const double xv = s.x.empty() ? double(i) : s.x[i];
      if (!std::isfinite(s.y[i])) continue;
      dx0 = std::min(dx0, xv), dx1 = std::max(dx1, xv);
      dy0 = std::min(dy0, s.y[i]), dy1 = std::max(dy1, s.y[i]);
      if (s.bars) dy0 = std::min(dy0, 0.0), dy1 = std::max(dy1, 0.0);
    }
  }
  if (!std::isfinite(dx0)) dx0 = 0, dx1 = 1, dy0 = 0, dy1 = 1;
  if (std::isnan(x0)) x0 = dx0;
  if (std::isnan(x1)) x1 = dx1;
  if (std::isnan(y0)) y0 = dy0;
  if (std::isnan(y1)) y1 = dy1;
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) {
    const double pad = std::max(1e-9, std::fabs(y0) * 0.05);
    y0 -= pad, y1 += pad;
  } else if (std::isnan(o.ymin) || std::isnan(o.ymax)) {
    const double pad = (y1 - y0) * 0.05;
    if (std::isnan(o.ymin)) y0 -= pad;
    if (std::isnan(o.ymax)) y1 += pad;
  }

  cv::Mat img(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 58, right = 12, top = o.title.empty() ? 12 : 26, bottom = o.xlabel.empty() ? 30 : 42;
  const cv::Rect area(left, top, o.width - left - right, o.height - top - bottom);
  auto px = [&](double v) { return area.x + int(std::lround((v - x0) / (x1 - x0) * area.width)); };
  auto py = [&](double v) { return area.y + area.height - int(std::lround((v - y0) / (y1 - y0) * area.height)); };

  // Grid and ticks.
  const cv::Scalar grid(230, 230, 230), ink(0, 0, 0);
  const double xs = detail::nice_step(x1 - x0, std::max(2, area.width / 80));
  for (double v = std::ceil(x0 / xs) * xs; v <= x1 + xs * 1e-9; v += xs) {
    cv::line(img, {px(v), area.y}, {px(v), area.y + area.height}, grid, 1);
    detail::text(img, detail::tick_text(v, xs), {px(v), area.y + area.height + 14}, 0.35, ink, 0);
  }
  const double ys = detail::nice_step(y1 - y0, std::max(2, area.height / 45));
  for (double v = std::ceil(y0 / ys) * ys; v <= y1 + ys * 1e-9; v += ys) {
    cv::line(img, {area.x, py(v)}, {area.x + area.width, py(v)}, grid, 1);
    detail::text(img, detail::tick_text(v, ys), {area.x - 4, py(v) + 4}, 0.35, ink, 1);
  }

  // Data, clipped to the axes.
  cv::Mat roi = img;
  for (const auto& s : series) {
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < s.y.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      const double xv = s.x.empty() ? double(i) : s.x[i];
      pts.emplace_back(px(xv), py(std::clamp(s.y[i], y0, y1)));
    }
    if (s.bars) {
      const int zero = py(std::clamp(0.0, y0, y1));
      int w = pts.size() > 1 ? std::max(1, int(0.8 * area.width / double(pts.size()))) : 8;
      for (const auto& p : pts)
        cv::rectangle(img, cv::Point(p.x - w / 2, std::min(p.y, zero)),
                      cv::Point(p.x - w / 2 + w - 1, std::max(p.y, zero)), s.colour, cv::FILLED);
    } else if (pts.size() == 1) {
      cv::circle(img, pts[0], 3, s.colour, cv::FILLED, cv::LINE_AA);
    } else if (pts.size() > 1) {
      cv::polylines(img, pts, false, s.colour, s.thickness, cv::LINE_AA);
    }
  }
  // White out what spilled over the frame, then the frame.
  cv::rectangle(img, cv::Rect(0, 0, o.width, area.y), cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(img, area, ink, 1);
  (void)roi;

  if (!o.title.empty()) detail::text(img, o.title, {o.width / 2, 17}, 0.45, ink, 0);
  if (!o.xlabel.empty()) detail::text(img, o.xlabel, {area.x + area.width / 2, o.height - 8}, 0.4, ink, 0);
  if (!o.ylabel.empty()) {  // rotated label on the left
    int base = 0;
    const cv::Size sz = cv::getTextSize(o.ylabel, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
    cv::Mat t(sz.height + base + 4, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(t, o.ylabel, {2, sz.height + 1}, cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
    cv::Mat r;
    cv::rotate(t, r, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int yy = std::max(0, area.y + area.height / 2 - r.rows / 2);
    if (r.rows + yy <= img.rows && r.cols + 2 <= left) r.copyTo(img(cv::Rect(2, yy, r.cols, r.rows)));
  }
  if (o.legend) {
    int n = 0, wmax = 0;
    for (const auto& s : series)
      if (!s.label.empty()) {
        int base = 0;
        wmax = std::max(wmax, cv::getTextSize(s.label, cv::FONT_HERSHEY_SIMPLEX, 0.35, 1, &base).width);
        ++n;
      }
    if (n > 0) {
      const int lw = wmax + 34, lh = 14 * n + 6;
      const cv::Rect box(area.x + area.width - lw - 4, o.legend_bottom ? area.y + area.height - lh - 4 : area.y + 4, lw, lh);
      cv::rectangle(img, box, cv::Scalar(255, 255, 255), cv::FILLED);
      cv::rectangle(img, box, cv::Scalar(160, 160, 160), 1);
      int k = 0;
      for (const auto& s : series) {
        if (s.label.empty()) continue;
        const int y = box.y + 12 + 14 * k++;
        cv::line(img, {box.x + 4, y - 4}, {box.x + 24, y - 4}, s.colour, 2, cv::LINE_AA);
        detail::text(img, s.label, {box.x + 28, y}, 0.35, ink);
      }
    }
  }
  return img;
}

// Histogram of values into bins equal bins over [lo, hi] (NaN = the data's range).
inline cv::Mat histogram(const PlotOptions& o, const std::vector<double>& values, int bins,
                         double lo = NAN, double hi = NAN, cv::Scalar colour = {180, 100, 30}) {
  util::require(bins >= 1 && bins <= 1000, "histogram bins", "must be in 1..1000");
  double a = lo, b = hi;
  if (std::isnan(a)) a = values.empty() ? 0 : *std::min_element(values.begin(), values.end());
  if (std::isnan(b)) b = values.empty() ? 1 : *std::max_element(values.begin(), values.end());
  if (b <= a) b = a + 1e-9 + std::fabs(a) * 1e-6;
  Series s;
  s.bars = true;
  s.colour = colour;
  s.y.assign(size_t(bins), 0.0);
  for (int i = 0; i < bins; ++i) s.x.push_back(a + (i + 0.5) * (b - a) / bins);
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    const int k = std::clamp(int((v - a) / (b - a) * bins), 0, bins - 1);
    s.y[size_t(k)] += 1;
  }
  PlotOptions p = o;
  if (std::isnan(p.xmin)) p.xmin = a;
  if (std::isnan(p.xmax)) p.xmax = b;
  if (std::isnan(p.ymin)) p.ymin = 0;
  p.legend = false;
  return line_plot(p, {s});
}

// Panels side by side, cols per row (white padding; all panels are resized to the first's size).
inline cv::Mat tile(const std::vector<cv::Mat>& panels, int cols) {
  util::require(!panels.empty(), "tile", "needs at least one panel");
  util::require(cols >= 1, "tile columns", "must be >= 1");
  const cv::Size sz = panels[0].size();
  const int rows = int((panels.size() + size_t(cols) - 1) / size_t(cols));
  const int c = std::min(cols, int(panels.size()));
  cv::Mat out(rows * sz.height, c * sz.width, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < panels.size(); ++i) {
    cv::Mat p;
    if (panels[i].size() != sz) cv::resize(panels[i], p, sz, 0, 0, cv::INTER_AREA);
    else p = panels[i];
    if (p.channels() == 1) cv::cvtColor(p, p, cv::COLOR_GRAY2BGR);
    p.copyTo(out(cv::Rect(int(i % size_t(cols)) * sz.width, int(i / size_t(cols)) * sz.height, sz.width, sz.height)));
  }
  return out;
}

// Writes img as PNG atomically (util::Error naming the path on failure).
inline void write_png(const std::string& path, const cv::Mat& img) {
  std::vector<uint8_t> buf;
  if (!cv::imencode(".png", img, buf, {cv::IMWRITE_PNG_COMPRESSION, 9}))
    throw util::Error(path + ": PNG encoding failed");
  util::write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

}  // namespace wmscene::plot
