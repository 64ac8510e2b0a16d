#include <cmath>
#include <cstring>

#include "features/gabor.hpp"
#include "features/ocl_engine.hpp"
#include "features/segment.hpp"
#include "util/timer.hpp"

namespace wmscene::features {

namespace {

constexpr int kVec = 16;  // pixels per work-item in the Gabor kernels (float16)
static_assert(kVec % 16 == 0, "window_column_sums reads 16 columns a work-item");
constexpr int kMaxDeviceWindow = 32;  // 8 x NP ushort slots in private memory

struct LambdaPass {
  int radius = 0;
  ocl::Kernel rows, cols;
  ocl::Buffer row_taps, col_taps, out_index;
  int planes = 0;
};

// Classifies the thetas of a set into theta = 0, theta = pi/2 and pairs (t, pi - t).
struct ThetaPlan {
  int zero = -1, ninety = -1;
  std::vector<std::pair<int, int>> pairs;
  bool ok = false;
  explicit ThetaPlan(const std::vector<double>& thetas) {
    std::vector<bool> used(thetas.size(), false);
    for (size_t i = 0; i < thetas.size(); ++i) {
      if (std::fabs(thetas[i]) < 1e-9) zero = static_cast<int>(i), used[i] = true;
      else if (std::fabs(thetas[i] - M_PI / 2) < 1e-9) ninety = static_cast<int>(i), used[i] = true;
    }
    for (size_t i = 0; i < thetas.size(); ++i) {
      if (used[i] || thetas[i] > M_PI / 2) continue;
      for (size_t j = 0; j < thetas.size(); ++j)
        if (!used[j] && j != i && std::fabs(thetas[j] - (M_PI - thetas[i])) < 1e-9) {
          pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
          used[i] = used[j] = true;
          break;
        }
    }
    ok = std::all_of(used.begin(), used.end(), [](bool u) { return u; });
  }
};

}  // namespace

struct OclEngine::Impl {
  FeatureParams params;
  ocl::Context ctx;
  GaborBank bank;
  std::vector<LambdaPass> passes;
  ocl::Kernel prepare, hist, column_sums, texture, texture_masked;
  bool segments = false;  // segment-aware windows: labels from segment_graph on the host
  int pad = 0;
  // Buffers for the current frame size.
  int width = 0, height = 0, stride = 0;  // stride: width rounded up to kVec
  ocl::Buffer d_labels;  // segment labels (int32 per pixel); one int when segments are off
  ocl::Buffer d_bgr, d_grey, d_bins, d_hist_bins, d_hist_counts, d_hist_len, d_rows, d_mag, d_sums, d_tex;

  Impl(const FeatureParams& p, const ocl::DeviceInfo& dev) : params(p), ctx(dev), bank(GaborSet::paper(p.gabor_set == 0 ? 1 : p.gabor_set)) {
    const int nn = p.window * p.window;
    int np2 = 1;
    while (np2 < nn) np2 <<= 1;
    const std::string common = "-cl-mad-enable -D H_BINS=" + std::to_string(p.h_bins) +
                               " -D S_BINS=" + std::to_string(p.s_bins) + " -D V_BINS=" +
                               std::to_string(p.v_bins) + " -D ACHROMATIC=" + (p.achromatic ? "1" : "0") + " -D WIN=" + std::to_string(p.window) +
                               " -D SHIFT=" + std::to_string(p.shift) + " -D NN=" + std::to_string(nn) + " -D NP=" + std::to_string(np2) +
                               " -D SEGMENTS=" + (p.segments != "none" ? "1" : "0");
    segments = p.segments != "none";
    prepare = ocl::Kernel(ctx.kernel("features.cl", common, "prepare"));
    hist = ocl::Kernel(ctx.kernel("features.cl", common, "hist_windows"));
    column_sums = ocl::Kernel(ctx.kernel("features.cl", common, "window_column_sums"));
    texture = ocl::Kernel(ctx.kernel("features.cl", common, "window_texture"));
    if (segments) texture_masked = ocl::Kernel(ctx.kernel("features.cl", common, "window_texture_masked"));
    if (p.gabor_set == 0) return;
    const GaborSet set = p.gabor();
    const ThetaPlan plan(set.thetas);
    const int nl = static_cast<int>(set.lambdas.size());
    pad = bank.max_radius();
    for (int l = 0; l < nl; ++l) {
      LambdaPass pass;
      pass.radius = set.radius(l);
      const int taps = 2 * pass.radius + 1;
      const int has0 = plan.zero >= 0, has90 = plan.ninety >= 0, npair = static_cast<int>(plan.pairs.size());
      const std::string opts = "-cl-mad-enable -D R=" + std::to_string(pass.radius) + " -D TAPS=" +
                               std::to_string(taps) + " -D NPAIR=" + std::to_string(npair) +
                               " -D HAS0=" + std::to_string(has0) + " -D HAS90=" + std::to_string(has90) +
                               " -D VEC=" + std::to_string(kVec);
      pass.rows = ocl::Kernel(ctx.kernel("gabor.cl", opts, "gabor_rows"));
      pass.cols = ocl::Kernel(ctx.kernel("gabor.cl", opts, "gabor_cols"));
      pass.planes = 2 * has0 + 2 * npair + has90;
      auto filt = [&](int theta_index) -> const GaborFilter& { return bank.filters()[theta_index * nl + l]; };
      std::vector<float> rt, ct;
      std::vector<int> outs;
      // Row taps for offsets 0..R (the kernel uses a(-t) = conj a(t)); column taps for all.
      const int r = pass.radius;
      for (int t = r; t < taps; ++t) {
        if (has0) {
          rt.push_back(static_cast<float>(filt(plan.zero).row[t].real()));
          rt.push_back(static_cast<float>(filt(plan.zero).row[t].imag()));
        }
        for (auto [a, b] : plan.pairs) {
          (void)b;
          rt.push_back(static_cast<float>(filt(a).row[t].real()));
          rt.push_back(static_cast<float>(filt(a).row[t].imag()));
        }
        if (has90) rt.push_back(static_cast<float>(filt(plan.ninety).row[t].real()));
      }
      for (int t = 0; t < taps; ++t) {
        if (has0) ct.push_back(static_cast<float>(filt(plan.zero).col[t].real()));
        for (auto [a, b] : plan.pairs) {
          (void)b;
          ct.push_back(static_cast<float>(filt(a).col[t].real()));
          ct.push_back(static_cast<float>(filt(a).col[t].imag()));
        }
        if (has90) {
          ct.push_back(static_cast<float>(filt(plan.ninety).col[t].real()));
          ct.push_back(static_cast<float>(filt(plan.ninety).col[t].imag()));
        }
      }
      if (has0) outs.push_back(plan.zero * nl + l);
      for (auto [a, b] : plan.pairs) {
        outs.push_back(a * nl + l);
        outs.push_back(b * nl + l);
      }
      if (has90) outs.push_back(plan.ninety * nl + l);
      pass.row_taps = upload(rt);
      pass.col_taps = upload(ct);
      pass.out_index = upload(outs);
      passes.push_back(std::move(pass));
    }
  }

  template <class T>
  ocl::Buffer upload(const std::vector<T>& v) {
    ocl::Buffer b(ctx, CL_MEM_READ_ONLY, v.size() * sizeof(T));
    CL_CHECK(clEnqueueWriteBuffer(ctx.queue(), b.get(), CL_TRUE, 0, v.size() * sizeof(T), v.data(), 0, nullptr, nullptr));
    return b;
  }

  void ensure_size(int w, int h) {
    if (w == width && h == height) return;
    width = w;
    height = h;
    stride = (w + kVec - 1) / kVec * kVec;
    const WindowGrid grid = WindowGrid::of(w, h, params);
    const size_t nn = static_cast<size_t>(params.window) * params.window;
    const size_t px = static_cast<size_t>(w) * h;
    d_bgr = ocl::Buffer(ctx, CL_MEM_READ_ONLY, px * 3);
    d_grey = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(stride + 2 * pad) * h * sizeof(float));
    d_bins = ocl::Buffer(ctx, CL_MEM_READ_WRITE, px * sizeof(uint16_t));
    d_hist_bins = ocl::Buffer(ctx, CL_MEM_WRITE_ONLY, grid.count() * nn * sizeof(uint16_t));
    d_hist_counts = ocl::Buffer(ctx, CL_MEM_WRITE_ONLY, grid.count() * nn * sizeof(uint16_t));
    d_hist_len = ocl::Buffer(ctx, CL_MEM_WRITE_ONLY, grid.count() * sizeof(int32_t));
    d_labels = ocl::Buffer(ctx, CL_MEM_READ_ONLY, (segments ? px : 1) * sizeof(int32_t));
    const int t = params.texture_dims();
    if (t > 0) {
      int max_planes = 0, max_r = 0;
      for (const auto& p : passes) max_planes = std::max(max_planes, p.planes), max_r = std::max(max_r, p.radius);
      d_rows = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(max_planes) * stride * (h + 2 * max_r) * sizeof(float));
      d_mag = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(t) * stride * h * sizeof(float));
      d_sums = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(t) * grid.rows * stride * sizeof(float));
      d_tex = ocl::Buffer(ctx, CL_MEM_WRITE_ONLY, static_cast<size_t>(grid.count()) * t * sizeof(float));
    }
  }

  void run2d(const ocl::Kernel& k, size_t gx, size_t gy) {
    const size_t global[2] = {gx, gy};
    CL_CHECK(clEnqueueNDRangeKernel(ctx.queue(), k.get(), 2, nullptr, global, nullptr, 0, nullptr, nullptr));
  }
  void run1d(const ocl::Kernel& k, size_t gx) {
    CL_CHECK(clEnqueueNDRangeKernel(ctx.queue(), k.get(), 1, nullptr, &gx, nullptr, 0, nullptr, nullptr));
  }

  // Host staging of one frame's raw results.
  struct Staging {
    WindowGrid grid;
    std::vector<uint16_t> bins, counts;
    std::vector<int32_t> len;
    std::vector<float> tex;
    cl_event done = nullptr;
    cv::Mat host;    // the frame being uploaded (normalise_colour's), alive until collected
    cv::Mat labels;  // its segment labels (segment-aware windows), alive until collected
  };

  // Queues the whole frame; results land in st when st.done completes. With times, waits
  // after each stage to time it.
  void enqueue(const cv::Mat& bgr8, Staging& st, StageTimes* times) {
    util::Stopwatch stage;
    st.host = normalise_colour(bgr8, params);
    const cv::Mat& bgr = st.host;
    auto mark = [&](double StageTimes::*slot) {
      if (!times) return;
      CL_CHECK(clFinish(ctx.queue()));
      times->*slot = stage.ms();
      stage.restart();
    };
    ensure_size(bgr.cols, bgr.rows);
    st.grid = WindowGrid::of(bgr.cols, bgr.rows, params);
    const int nwin = st.grid.count();
    const size_t nn = static_cast<size_t>(params.window) * params.window;
    const int w = bgr.cols, h = bgr.rows, pw = stride + 2 * pad;
    cl_command_queue q = ctx.queue();
    CL_CHECK(clEnqueueWriteBuffer(q, d_bgr.get(), CL_FALSE, 0, static_cast<size_t>(w) * h * 3, bgr.data, 0, nullptr, nullptr));
    if (segments) {
      st.labels = segment_graph(bgr, params.segment);
      CL_CHECK(clEnqueueWriteBuffer(q, d_labels.get(), CL_FALSE, 0, static_cast<size_t>(w) * h * sizeof(int32_t),
                                    st.labels.data, 0, nullptr, nullptr));
    }
    mark(&StageTimes::upload_ms);
    prepare.arg(0, d_bgr).arg(1, w).arg(2, h).arg(3, pad).arg(4, pw).arg(5, d_grey).arg(6, d_bins);
    run2d(prepare, static_cast<size_t>(pw), static_cast<size_t>(h));
    mark(&StageTimes::prepare_ms);
    hist.arg(0, d_bins).arg(1, w).arg(2, st.grid.cols).arg(3, nwin).arg(4, d_hist_bins).arg(5, d_hist_counts).arg(6, d_hist_len).arg(7, d_labels);
    run1d(hist, static_cast<size_t>((nwin + 15) / 16));  // 16 windows a work-item
    mark(&StageTimes::hist_ms);
    const int t = params.texture_dims();
    if (t > 0) {
      for (auto& pass : passes) {
        pass.rows.arg(0, d_grey).arg(1, stride).arg(2, h).arg(3, pad).arg(4, pw).arg(5, pass.row_taps).arg(6, d_rows);
        run2d(pass.rows, static_cast<size_t>(stride / kVec), static_cast<size_t>(h + 2 * pass.radius));
        pass.cols.arg(0, d_rows).arg(1, stride).arg(2, h).arg(3, pass.col_taps).arg(4, pass.out_index).arg(5, d_mag);
        run2d(pass.cols, static_cast<size_t>(stride / kVec), static_cast<size_t>(h));
      }
      mark(&StageTimes::gabor_ms);
      column_sums.arg(0, d_mag).arg(1, stride).arg(2, h).arg(3, st.grid.rows).arg(4, d_sums);
      const size_t global3[3] = {static_cast<size_t>(stride / 16), static_cast<size_t>(st.grid.rows), static_cast<size_t>(t)};
      CL_CHECK(clEnqueueNDRangeKernel(q, column_sums.get(), 3, nullptr, global3, nullptr, 0, nullptr, nullptr));
      texture.arg(0, d_sums).arg(1, stride).arg(2, st.grid.rows).arg(3, st.grid.cols).arg(4, nwin).arg(5, t).arg(6, d_tex);
      run1d(texture, static_cast<size_t>(nwin));
      if (segments) {  // the windows that cross a segment's edge, over their kept pixels
        texture_masked.arg(0, d_mag).arg(1, stride).arg(2, w).arg(3, h).arg(4, st.grid.cols).arg(5, nwin).arg(6, t)
            .arg(7, d_labels).arg(8, d_tex);
        run1d(texture_masked, static_cast<size_t>(nwin));
      }
      mark(&StageTimes::texture_ms);
    }
    st.bins.resize(nwin * nn);
    st.counts.resize(nwin * nn);
    st.len.resize(nwin);
    st.tex.resize(static_cast<size_t>(nwin) * t);
    CL_CHECK(clEnqueueReadBuffer(q, d_hist_len.get(), CL_FALSE, 0, nwin * sizeof(int32_t), st.len.data(), 0, nullptr, nullptr));
    CL_CHECK(clEnqueueReadBuffer(q, d_hist_bins.get(), CL_FALSE, 0, nwin * nn * sizeof(uint16_t), st.bins.data(), 0, nullptr, nullptr));
    CL_CHECK(clEnqueueReadBuffer(q, d_hist_counts.get(), CL_FALSE, 0, nwin * nn * sizeof(uint16_t), st.counts.data(), 0, nullptr, nullptr));
    if (t > 0)
      CL_CHECK(clEnqueueReadBuffer(q, d_tex.get(), CL_FALSE, 0, st.tex.size() * sizeof(float), st.tex.data(), 0, nullptr, nullptr));
    CL_CHECK(clEnqueueMarkerWithWaitList(q, 0, nullptr, &st.done));
    CL_CHECK(clFlush(q));
    if (times) {
      CL_CHECK(clWaitForEvents(1, &st.done));
      times->download_ms = stage.ms();
    }
  }

  FrameFeatures collect(Staging& st) {
    CL_CHECK(clWaitForEvents(1, &st.done));
    clReleaseEvent(st.done);
    st.done = nullptr;
    FrameFeatures out;
    out.params = params;
    out.grid = st.grid;
    FeatureSet& fs = out.set;
    fs.hist_bins = params.hist_bins();
    fs.texture_dims = params.texture_dims();
    fs.window_pixels = params.window * params.window;
    const size_t nn = static_cast<size_t>(fs.window_pixels);
    const int nwin = st.grid.count();
    size_t total = 0;
    for (int w = 0; w < nwin; ++w) {
      if (st.len[w] < 1 || static_cast<size_t>(st.len[w]) > nn) throw util::Error("OpenCL: hist_windows returned a bad bin count");
      total += st.len[w];
    }
    fs.hist_indices.resize(total);
    fs.hist_counts.resize(total);
    fs.hist_indptr.resize(static_cast<size_t>(nwin) + 1);
    size_t k = 0;
    for (int w = 0; w < nwin; ++w) {
      const uint16_t* b = st.bins.data() + w * nn;
      const uint16_t* c = st.counts.data() + w * nn;
      const size_t first = k;
      for (int i = 0; i < st.len[w]; ++i, ++k) {
        fs.hist_indices[k] = b[i];
        fs.hist_counts[k] = c[i];
      }
      if (segments) rescale_counts(fs.hist_counts.data() + first, k - first, static_cast<int>(nn));
      fs.hist_indptr[w + 1] = static_cast<int64_t>(k);
    }
    fs.texture = std::move(st.tex);
    if (segments && params.segment.pool == "segment") pool_segments(out, st.labels);
    return out;
  }
};

bool OclEngine::supports(const FeatureParams& p) {
  if (p.window > kMaxDeviceWindow) return false;
  if (p.gabor_set == 0) return true;
  const GaborSet set = p.gabor();
  return ThetaPlan(set.thetas).ok && set.gamma == 1.0;
}

OclEngine::OclEngine(const FeatureParams& params, const ocl::DeviceInfo& device)
    : impl_(std::make_unique<Impl>(params, device)) {}
OclEngine::~OclEngine() = default;

FrameFeatures OclEngine::extract(const cv::Mat& bgr8, StageTimes* times) {
  util::Stopwatch clock;
  Impl::Staging st;
  impl_->enqueue(bgr8, st, times);
  FrameFeatures f = impl_->collect(st);
  if (times) times->total_ms = clock.ms();
  return f;
}

std::vector<FrameFeatures> OclEngine::extract_batch(const std::vector<cv::Mat>& frames) {
  std::vector<FrameFeatures> out;
  out.reserve(frames.size());
  Impl::Staging slot[2];
  for (size_t i = 0; i < frames.size(); ++i) {
    impl_->enqueue(frames[i], slot[i % 2], nullptr);
    if (i > 0) out.push_back(impl_->collect(slot[(i - 1) % 2]));  // packs while frame i runs
  }
  if (!frames.empty()) out.push_back(impl_->collect(slot[(frames.size() - 1) % 2]));
  return out;
}

std::string OclEngine::device_name() const {
  const auto& d = impl_->ctx.device();
  return "opencl:" + std::to_string(d.flat_index) + " (" + d.device_name + ")";
}

}  // namespace wmscene::features
