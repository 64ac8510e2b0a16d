#include "features/segment.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "features/extract.hpp"
#include "util/error.hpp"
#include "util/union_find.hpp"

namespace wmscene::features {

namespace {

constexpr double kWeightScale = 16.0;  // integer weight = round(16 * distance)

void check(const cv::Mat& bgr8, const SegmentParams& p) {
  util::require(bgr8.type() == CV_8UC3 && !bgr8.empty(), "segment", "needs a non-empty 8-bit BGR frame");
  p.Check();
}

// Labels numbered 0.. in raster order of their first pixel, from any root-per-pixel array.
std::vector<int32_t> raster_labels(const std::vector<uint32_t>& root) {
  std::vector<int32_t> id(root.size(), -1), out(root.size());
  int32_t next = 0;
  for (size_t i = 0; i < root.size(); ++i) {
    int32_t& l = id[root[i]];
    if (l < 0) l = next++;
    out[i] = l;
  }
  return out;
}

// The union-find with each root's size and Int(C) (the heaviest MST edge inside it).
struct Components {
  util::UnionFind uf;
  std::vector<uint32_t> size;
  std::vector<double> internal;  // in real weight units
  explicit Components(size_t n) : uf(n), size(n, 1), internal(n, 0.0) {}
  uint32_t find(uint32_t x) { return uf.find(x); }
  void unite(uint32_t a, uint32_t b, double w) {  // a, b roots
    if (size[a] < size[b] || (size[a] == size[b] && a > b)) std::swap(a, b);
    uf.parent[b] = a;
    size[a] += size[b];
    internal[a] = w;  // edges come in ascending order: w is the heaviest inside the union
  }
};

}  // namespace

cv::Mat segment_prepare(const cv::Mat& bgr8, const SegmentParams& p) {
  check(bgr8, p);
  cv::Mat small = bgr8;
  if (p.scale > 1)  // area average on the 8-bit frame (rounded), a quarter of the float work at scale 2
    cv::resize(bgr8, small, cv::Size((bgr8.cols + p.scale - 1) / p.scale, (bgr8.rows + p.scale - 1) / p.scale), 0, 0,
               cv::INTER_AREA);
  cv::Mat f;
  small.convertTo(f, CV_32FC3);
  if (p.sigma > 0) {
    const int radius = std::max(1, static_cast<int>(std::ceil(4 * p.sigma)));
    cv::Mat s;
    cv::GaussianBlur(f, s, cv::Size(2 * radius + 1, 2 * radius + 1), p.sigma, p.sigma, cv::BORDER_REFLECT_101);
    f = s;
  }
  return f;
}

std::vector<PixelEdge> segment_edges(const cv::Mat& s) {
  const int w = s.cols, h = s.rows;
  static const int dx[4] = {1, 0, 1, -1}, dy[4] = {0, 1, 1, 1};
  std::vector<PixelEdge> edges(static_cast<size_t>(w) * h * 4);
  size_t n = 0;
  uint32_t max_w = 0;
  for (int y = 0; y < h; ++y) {
    const float* row = s.ptr<float>(y);
    const float* next = y + 1 < h ? s.ptr<float>(y + 1) : nullptr;
    for (int x = 0; x < w; ++x) {
      const float* a = row + 3 * x;
      for (int d = 0; d < 4; ++d) {
        const int x2 = x + dx[d];
        if (x2 < 0 || x2 >= w || (dy[d] == 1 && !next)) continue;
        const float* b = (dy[d] ? next : row) + 3 * x2;
        const float d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
        const auto q = static_cast<uint32_t>(float(kWeightScale) * std::sqrt(d0 * d0 + d1 * d1 + d2 * d2) + 0.5f);
        edges[n++] = {static_cast<uint32_t>(y * w + x), static_cast<uint32_t>((y + dy[d]) * w + x2), q};
        max_w = std::max(max_w, q);
      }
    }
  }
  edges.resize(n);
  // Counting sort by weight, stable: the (w, index) order.
  std::vector<uint32_t> start(static_cast<size_t>(max_w) + 2, 0);
  for (const PixelEdge& e : edges) ++start[e.w + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<PixelEdge> sorted(edges.size());
  for (const PixelEdge& e : edges) sorted[start[e.w]++] = e;
  return sorted;
}

cv::Mat segment_graph(const cv::Mat& bgr8, const SegmentParams& p) {
  const cv::Mat s = segment_prepare(bgr8, p);
  const std::vector<PixelEdge> edges = segment_edges(s);
  Components uf(static_cast<size_t>(s.cols) * s.rows);
  for (const PixelEdge& e : edges) {
    const uint32_t a = uf.find(e.a), b = uf.find(e.b);
    if (a == b) continue;
    const double w = e.w / kWeightScale;
    if (w <= std::min(uf.internal[a] + p.k / uf.size[a], uf.internal[b] + p.k / uf.size[b])) uf.unite(a, b, w);
  }
  for (const PixelEdge& e : edges) {
    const uint32_t a = uf.find(e.a), b = uf.find(e.b);
    if (a != b && (uf.size[a] < static_cast<uint32_t>(p.min_size) || uf.size[b] < static_cast<uint32_t>(p.min_size)))
      uf.unite(a, b, std::max({uf.internal[a], uf.internal[b], e.w / kWeightScale}));
  }
  std::vector<uint32_t> root(uf.size.size());
  for (uint32_t i = 0; i < root.size(); ++i) root[i] = uf.find(i);
  const std::vector<int32_t> small = raster_labels(root);
  cv::Mat out(bgr8.size(), CV_32S);
  for (int y = 0; y < out.rows; ++y) {
    const int32_t* src = small.data() + static_cast<size_t>(std::min(y / p.scale, s.rows - 1)) * s.cols;
    auto* dst = out.ptr<int32_t>(y);
    for (int x = 0; x < out.cols; ++x) dst[x] = src[std::min(x / p.scale, s.cols - 1)];
  }
  return out;
}

std::vector<int32_t> segment_reference(const cv::Mat& s, const SegmentParams& p) {
  const size_t n = static_cast<size_t>(s.cols) * s.rows;
  const std::vector<PixelEdge> edges = segment_edges(s);
  // label[i]: the smallest pixel index of i's component; members and Int per label.
  std::vector<uint32_t> label(n);
  std::iota(label.begin(), label.end(), 0u);
  std::vector<std::vector<uint32_t>> members(n);
  for (uint32_t i = 0; i < n; ++i) members[i] = {i};
  std::vector<double> internal(n, 0.0);
  auto merge = [&](uint32_t a, uint32_t b, double w) {
    const uint32_t keep = std::min(a, b), gone = std::max(a, b);
    for (uint32_t m : members[gone]) label[m] = keep;
    members[keep].insert(members[keep].end(), members[gone].begin(), members[gone].end());
    members[gone].clear();
    internal[keep] = w;
  };
  for (const PixelEdge& e : edges) {
    const uint32_t a = label[e.a], b = label[e.b];
    if (a == b) continue;
    const double w = e.w / kWeightScale;
    const double ta = internal[a] + p.k / static_cast<double>(members[a].size());
    const double tb = internal[b] + p.k / static_cast<double>(members[b].size());
    if (w <= std::min(ta, tb)) merge(a, b, w);
  }
  for (const PixelEdge& e : edges) {
    const uint32_t a = label[e.a], b = label[e.b];
    if (a != b && (members[a].size() < static_cast<size_t>(p.min_size) || members[b].size() < static_cast<size_t>(p.min_size)))
      merge(a, b, std::max({internal[a], internal[b], e.w / kWeightScale}));
  }
  return raster_labels(label);
}

void pool_segments(FrameFeatures& f, const cv::Mat& labels) {
  const WindowGrid& g = f.grid;
  const FeatureSet& in = f.set;
  const int n = g.window, nwin = g.count();
  util::require(labels.type() == CV_32S && labels.cols >= g.cols * g.shift && labels.rows >= 1, "pool_segments",
                "needs the frame's CV_32S segment labels");
  util::require(in.rows() == static_cast<size_t>(nwin), "pool_segments", "needs one row per window of the grid");
  // Windows grouped by their centre's segment, groups in order of their first window.
  std::vector<int32_t> centre(static_cast<size_t>(nwin));
  for (int w = 0; w < nwin; ++w) centre[static_cast<size_t>(w)] = labels.at<int32_t>(g.y(w) + n / 2, g.x(w) + n / 2);
  std::vector<int32_t> sorted = centre;
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  std::vector<std::vector<int>> members(sorted.size());
  std::vector<size_t> group(static_cast<size_t>(nwin));
  for (int w = 0; w < nwin; ++w) {
    group[static_cast<size_t>(w)] = static_cast<size_t>(std::lower_bound(sorted.begin(), sorted.end(), centre[static_cast<size_t>(w)]) - sorted.begin());
    members[group[static_cast<size_t>(w)]].push_back(w);
  }
  // One pooled row per group.
  FeatureSet pooled;
  pooled.hist_bins = in.hist_bins;
  pooled.texture_dims = in.texture_dims;
  pooled.window_pixels = in.window_pixels;
  const int t = in.texture_dims, gabor = f.params.gabor_dims();
  util::require(t == f.params.texture_dims(), "pool_segments", "needs the features of its parameters");
  std::vector<uint64_t> dense(static_cast<size_t>(in.hist_bins), 0), sums, shares;
  std::vector<int32_t> touched;
  std::vector<double> tex(static_cast<size_t>(t));
  for (const auto& m : members) {
    touched.clear();
    std::fill(tex.begin(), tex.end(), 0.0);
    for (int w : m) {
      for (int64_t k = in.hist_indptr[static_cast<size_t>(w)]; k < in.hist_indptr[static_cast<size_t>(w) + 1]; ++k) {
        const int32_t b = in.hist_indices[static_cast<size_t>(k)];
        if (dense[static_cast<size_t>(b)] == 0) touched.push_back(b);
        dense[static_cast<size_t>(b)] += in.hist_counts[static_cast<size_t>(k)];
      }
      const float* row = in.texture_row(static_cast<size_t>(w));
      for (int j = 0; j < t; ++j) tex[static_cast<size_t>(j)] += row[j];
    }
    std::sort(touched.begin(), touched.end());
    sums.resize(touched.size());
    shares.resize(touched.size());
    for (size_t i = 0; i < touched.size(); ++i) sums[i] = dense[static_cast<size_t>(touched[i])], dense[static_cast<size_t>(touched[i])] = 0;
    apportion(sums.data(), sums.size(), static_cast<uint64_t>(in.window_pixels), shares.data());
    for (size_t i = 0; i < touched.size(); ++i)
      if (shares[i] > 0) {
        pooled.hist_indices.push_back(touched[i]);
        pooled.hist_counts.push_back(static_cast<uint16_t>(shares[i]));
      }
    pooled.hist_indptr.push_back(static_cast<int64_t>(pooled.hist_indices.size()));
    double total = 0;  // of the Gabor block's means (the gradient block's mean keeps its own scale)
    for (int j = 0; j < gabor; ++j) total += tex[static_cast<size_t>(j)] / static_cast<double>(m.size());
    for (int j = 0; j < t; ++j) {
      const double mean = tex[static_cast<size_t>(j)] / static_cast<double>(m.size());
      pooled.texture.push_back(static_cast<float>(j < gabor && total > 0 ? mean / total : mean));
    }
  }
  f.set = pooled.subset(group);  // every window takes its group's row
}

}  // namespace wmscene::features
