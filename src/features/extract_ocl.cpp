#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "features/gabor.hpp"
#include "features/gradient.hpp"
#include "features/ocl_engine.hpp"
#include "features/segment.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"

namespace wmscene::features {

namespace {

constexpr int kStrideAlign = 16;  // row stride: a multiple of every legal gabor_vec and colsum_vec
constexpr int kMaxDeviceWindow = 32;  // hist_windows: NP ushort slots a window (private: x LANES)
constexpr size_t kMaxHistGroupPrivate = size_t(1) << 20;  // hist_windows, private: slots of a chosen group
// ... and of a group a tuning fixes: a CPU runtime keeps a group's private arrays on one thread's
// stack (8 MiB by default on Linux), so a larger group is refused rather than run into a crash.
constexpr size_t kMaxFixedHistGroupPrivate = size_t(4) << 20;

// The tap buffers of one wavelength (tuning-independent).
struct LambdaPass {
  int radius = 0;
  ocl::Buffer row_taps, col_taps, out_index;
  int planes = 0;
};

// The kernels built for one tuning.
struct TunedKernels {
  Tuning tuning;
  ocl::Kernel prepare, hist, column_sums, texture, texture_rows, texture_masked;
  std::vector<std::pair<ocl::Kernel, ocl::Kernel>> gabor;  // (rows, cols) per wavelength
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

size_t round_up(size_t n, size_t m) { return m == 0 ? n : (n + m - 1) / m * m; }

// Work-group products a tuning asks for, with the kernel each belongs to.
std::vector<std::pair<const char*, size_t>> group_sizes(const Tuning& t) {
  return {{"prepare", static_cast<size_t>(t.prepare_wg_x) * t.prepare_wg_y},
          {"hist_windows", static_cast<size_t>(t.hist_mem ? t.hist_local_wg : t.hist_wg)},
          {"gabor_rows", static_cast<size_t>(t.gabor_rows_wg_x) * t.gabor_rows_wg_y},
          {"gabor_cols", static_cast<size_t>(t.gabor_cols_wg_x) * t.gabor_cols_wg_y},
          {"window_column_sums", static_cast<size_t>(t.colsum_wg_x)},
          {"window_texture", static_cast<size_t>(t.texture_wg)}};
}

// The private sort slots of one work-item of the private-memory histogram kernel, in bytes.
size_t hist_item_private(const Tuning& t, int np) { return static_cast<size_t>(np) * t.hist_lanes * sizeof(uint16_t); }

// "" when the device can run the tuning (work-group sizes, local memory), else why not.
std::string device_problem(const Tuning& t, const ocl::DeviceInfo& dev, int np) {
  for (auto [kernel, n] : group_sizes(t))
    if (dev.max_work_group > 0 && n > dev.max_work_group)
      return std::string(kernel) + " asks for " + std::to_string(n) + " work-items, the device allows " + std::to_string(dev.max_work_group);
  const size_t local = static_cast<size_t>(np) * 2 + (static_cast<size_t>(t.hist_local_wg) + 1) * 4 + (static_cast<size_t>(np) + 1) * 4;
  if (t.hist_mem == 1 && dev.local_mem > 0 && local > dev.local_mem)
    return "hist_mem 1 needs " + std::to_string(local) + " bytes of local memory, the device has " + std::to_string(dev.local_mem);
  const size_t group_private = static_cast<size_t>(t.hist_wg) * hist_item_private(t, np);
  if (t.hist_mem == 0 && group_private > kMaxFixedHistGroupPrivate)
    return "hist_wg " + std::to_string(t.hist_wg) + " gives a group " + std::to_string(group_private) +
           " bytes of private sort slots, more than " + std::to_string(kMaxFixedHistGroupPrivate);
  return "";
}

// Throws when a built kernel cannot run the work-group it was built for (registers, local memory).
void check_group(const ocl::Kernel& k, const ocl::DeviceInfo& dev, const char* name, size_t wanted) {
  if (wanted == 0) return;
  size_t most = 0;
  CL_CHECK(clGetKernelWorkGroupInfo(k.get(), dev.device_id, CL_KERNEL_WORK_GROUP_SIZE, sizeof most, &most, nullptr));
  if (wanted > most)
    throw util::Error(std::string("OpenCL: ") + name + " was built for " + std::to_string(wanted) + " work-items a group, the device runs it with at most " + std::to_string(most));
}

}  // namespace

struct OclEngine::Impl {
  FeatureParams params;
  std::shared_ptr<ocl::Context> ctx_owner;
  ocl::Context& ctx;
  GaborBank bank;
  std::vector<LambdaPass> passes;
  EngineTuning request;
  TuningLookup lookup;       // the tuning in use and where it came from
  std::string size_class;    // the frame size class it was chosen for
  TunedKernels k;
  std::string common;        // the -D options of features.cl that are not tunables
  int np = 1;                // slots of a window's sort (power of two >= N * N)
  int gblock = 1;            // rows of a block sum (gabor_sums): gcd(N, M)
  std::vector<int> has;      // per wavelength: has0, has90, npair (gabor.cl options)
  bool segments = false;  // segment-aware windows: labels from segment_graph on the host
  int pad = 0;
  // Buffers for the current frame size and tuning.
  int width = 0, height = 0, stride = 0;  // stride: width rounded up to kStrideAlign
  Tuning buffers_for;                       // the tuning the buffers were sized for (gabor_band)
  int plane_rows = 0;                       // rows of one plane of d_rows (a band + 2 max radius)
  ocl::Buffer d_labels;  // segment labels (int32 per pixel); one int when segments are off
  ocl::Buffer d_bgr, d_grey, d_bins, d_hist_bins, d_hist_counts, d_hist_len, d_rows, d_mag, d_sums, d_tex;

  Impl(const FeatureParams& p, std::shared_ptr<ocl::Context> c, const EngineTuning& req)
      : params(p), ctx_owner(std::move(c)), ctx(*ctx_owner), bank(GaborSet::paper(p.gabor_set == 0 ? 1 : p.gabor_set)), request(req) {
    const int nn = p.window * p.window;
    while (np < nn) np <<= 1;
    common = "-cl-mad-enable -D H_BINS=" + std::to_string(p.h_bins) +
             " -D S_BINS=" + std::to_string(p.s_bins) + " -D V_BINS=" +
             std::to_string(p.v_bins) + " -D ACHROMATIC=" + (p.achromatic ? "1" : "0") + " -D WIN=" + std::to_string(p.window) +
             " -D SHIFT=" + std::to_string(p.shift) + " -D NN=" + std::to_string(nn) + " -D NP=" + std::to_string(np) +
             " -D SEGMENTS=" + (p.segments != "none" ? "1" : "0");
    segments = p.segments != "none";
    gblock = std::gcd(p.window, p.shift);
    common += " -D GBLOCK=" + std::to_string(gblock);
    if (p.gabor_set != 0) make_taps();
    select(frame_size_class(720, 480));  // the design's frame; another size class re-selects at its first frame
  }

  void make_taps() {
    const GaborSet set = params.gabor();
    const ThetaPlan plan(set.thetas);
    const int nl = static_cast<int>(set.lambdas.size());
    pad = bank.max_radius();
    const int has0 = plan.zero >= 0, has90 = plan.ninety >= 0, npair = static_cast<int>(plan.pairs.size());
    has = {has0, has90, npair};
    for (int l = 0; l < nl; ++l) {
      LambdaPass pass;
      pass.radius = set.radius(l);
      const int taps = 2 * pass.radius + 1;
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

  // Whether the column pass writes block sums: asked for, and no segment-aware windows (whose
  // masked texture reads every pixel's magnitude).
  bool block_sums(const Tuning& t) const { return t.gabor_sums == 1 && !segments; }

  // Builds every kernel for tuning `asked` (programs come from the context's cache when built
  // before); with segment-aware windows the kernels are built without block sums.
  TunedKernels build(const Tuning& asked) {
    TunedKernels out;
    out.tuning = asked;
    Tuning t = asked;
    t.gabor_sums = block_sums(asked) ? 1 : 0;
    const auto& dev = ctx.device();
    auto features_kernel = [&](const char* name) { return ocl::Kernel(ctx.kernel("features.cl", common + tuning_defines(t, name, request.program_per_kernel), name)); };
    out.prepare = features_kernel("prepare");
    out.hist = features_kernel("hist_windows");
    if (t.texture_rows > 0) {
      out.texture_rows = features_kernel("window_texture_rows");
    } else {
      out.column_sums = features_kernel("window_column_sums");
      out.texture = features_kernel("window_texture");
    }
    if (segments) out.texture_masked = features_kernel("window_texture_masked");
    const auto sizes = group_sizes(t);
    check_group(out.prepare, dev, "prepare", sizes[0].second);
    check_group(out.hist, dev, "hist_windows", sizes[1].second);
    if (t.texture_rows == 0) {
      check_group(out.column_sums, dev, "window_column_sums", sizes[4].second);
      check_group(out.texture, dev, "window_texture", sizes[5].second);
    }
    if (segments) check_group(out.texture_masked, dev, "window_texture_masked", sizes[5].second);
    for (const auto& pass : passes) {
      const std::string opts = "-cl-mad-enable -D GBLOCK=" + std::to_string(gblock) + " -D R=" + std::to_string(pass.radius) + " -D TAPS=" +
                               std::to_string(2 * pass.radius + 1) + " -D NPAIR=" + std::to_string(has[2]) +
                               " -D HAS0=" + std::to_string(has[0]) + " -D HAS90=" + std::to_string(has[1]);
      out.gabor.emplace_back(ocl::Kernel(ctx.kernel("gabor.cl", opts + tuning_defines(t, "gabor_rows", request.program_per_kernel), "gabor_rows")),
                             ocl::Kernel(ctx.kernel("gabor.cl", opts + tuning_defines(t, "gabor_cols", request.program_per_kernel), "gabor_cols")));
      check_group(out.gabor.back().first, dev, "gabor_rows", sizes[2].second);
      check_group(out.gabor.back().second, dev, "gabor_cols", sizes[3].second);
    }
    return out;
  }

  DeviceKey key_for(const std::string& cls) const {
    const auto& d = ctx.device();
    return DeviceKey{d.platform_name, d.device_name, d.driver, cls, d.type == "CPU" ? host_cpu_id() : ""};
  }

  // Chooses and builds the tuning for frames of size class cls.
  void select(const std::string& cls) {
    TuningLookup found;
    if (request.fixed) {
      if (const std::string bad = request.fixed->problem(); !bad.empty()) throw util::Error("feature engine tuning: " + bad);
      if (const std::string bad = device_problem(*request.fixed, ctx.device(), np); !bad.empty())
        throw util::Error("feature engine tuning: " + bad);
      found.tuning = *request.fixed;
      found.source = "fixed";
    } else {
      found = lookup_tuning(key_for(cls), request.file);
      if (found.tuned())
        if (const std::string bad = device_problem(found.tuning, ctx.device(), np); !bad.empty()) {
          found.warning = "tuning from the " + found.source + " ignored, defaults used: " + bad;
          found.tuning = Tuning{}, found.source = "default";
        }
    }
    if (!k.hist.get() || found.tuning != k.tuning) {  // else built already (another size class, the same tuning)
      try {
        k = build(found.tuning);
      } catch (const std::exception& e) {
        if (request.fixed || !found.tuned()) throw;
        std::string why = e.what();
        why = why.substr(0, why.find('\n'));  // the first line: no compiler log in a one-line warning
        found.warning = "tuning from the " + found.source + " did not build, defaults used: " + why;
        found.tuning = Tuning{}, found.source = "default";
        k = build(found.tuning);
      }
    }
    const bool first = lookup.source == "default" && lookup.warning.empty() && size_class.empty();
    const bool changed = first || found.source != lookup.source || found.tuning != lookup.tuning;
    if (!request.fixed && changed) {  // at start, and when another size class changes the tuning
      if (!found.warning.empty()) util::log().warn("feature engine: {}", found.warning);
      util::log().info("feature engine on {}: {} for {} frames{}", ctx.device().device_name, found.tuned() ? "tuned" : "default",
                       cls, found.tuned() ? " (" + found.source + ")" : "");
    }
    lookup = found;
    size_class = cls;
  }

  template <class T>
  ocl::Buffer upload(const std::vector<T>& v) {
    ocl::Buffer b(ctx, CL_MEM_READ_ONLY, v.size() * sizeof(T));
    CL_CHECK(clEnqueueWriteBuffer(ctx.queue(), b.get(), CL_TRUE, 0, v.size() * sizeof(T), v.data(), 0, nullptr, nullptr));
    return b;
  }

  // The rows the column pass computes: all of them, or with block sums those the windows cover
  // (a multiple of gblock).
  int gabor_rows_needed(int h) const {
    if (!block_sums(k.tuning)) return h;
    const WindowGrid grid = WindowGrid::of(width, h, params);
    return (grid.rows - 1) * params.shift + params.window;
  }
  // Output rows a band: the tuning's (with block sums a multiple of gblock), at most the rows needed.
  int band_rows(int h) const {
    const int need = gabor_rows_needed(h);
    const int b = k.tuning.gabor_band == 0 ? need : std::min(k.tuning.gabor_band, need);
    return block_sums(k.tuning) ? std::max(gblock, b / gblock * gblock) : b;
  }

  void ensure_size(int w, int h) {
    if (!request.fixed && frame_size_class(w, h) != size_class) select(frame_size_class(w, h));
    if (w == width && h == height && buffers_for == k.tuning) return;
    width = w;
    height = h;
    buffers_for = k.tuning;
    stride = (w + kStrideAlign - 1) / kStrideAlign * kStrideAlign;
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
    const int t = params.gabor_dims();
    if (t > 0) {
      int max_planes = 0, max_r = 0;
      for (const auto& p : passes) max_planes = std::max(max_planes, p.planes), max_r = std::max(max_r, p.radius);
      plane_rows = band_rows(h) + 2 * max_r;
      d_rows = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(max_planes) * stride * plane_rows * sizeof(float));
      const int mag_rows = block_sums(k.tuning) ? gabor_rows_needed(h) / gblock : h;  // a plane's rows, or its blocks
      d_mag = ocl::Buffer(ctx, CL_MEM_READ_WRITE, static_cast<size_t>(t) * stride * mag_rows * sizeof(float));
      // The column sums, or window_texture_rows' scratch rows (a work-item's 2 * stride + GBLOCK + 32 floats).
      const size_t sums = k.tuning.texture_rows == 0
                              ? static_cast<size_t>(t) * grid.rows * stride
                              : static_cast<size_t>((grid.rows + k.tuning.texture_rows - 1) / k.tuning.texture_rows) * (2 * stride + gblock + 32);
      d_sums = ocl::Buffer(ctx, CL_MEM_READ_WRITE, sums * sizeof(float));
      d_tex = ocl::Buffer(ctx, CL_MEM_WRITE_ONLY, static_cast<size_t>(grid.count()) * t * sizeof(float));
    }
  }

  // Enqueues k over global (rounded up to the work-group, which the kernels' bounds checks
  // absorb); a local size of 0: the runtime chooses.
  void run(const ocl::Kernel& kern, std::vector<size_t> global, std::vector<size_t> local) {
    const bool fixed = local[0] > 0;
    for (size_t d = 0; d < global.size(); ++d) {
      if (!fixed) local[d] = 0;
      global[d] = round_up(global[d], local[d]);
    }
    CL_CHECK(clEnqueueNDRangeKernel(ctx.queue(), kern.get(), static_cast<cl_uint>(global.size()), nullptr, global.data(),
                                    fixed ? local.data() : nullptr, 0, nullptr, nullptr));
  }

  // The private-memory histogram's work-group: the tuning's, or with hist_wg 0 the runtime's
  // choice, unless the items of one group could hold more than kMaxHistGroupPrivate of private
  // slots. Then it is the largest power of two that fits. A CPU runtime keeps a group's private
  // arrays on one thread's stack: PoCL chose 2048 work-items (16 MiB) for a 1920x1080 frame
  // and crashed.
  size_t hist_group(const Tuning& tn, int nwin) const {
    if (tn.hist_wg > 0) return static_cast<size_t>(tn.hist_wg);
    const size_t item = hist_item_private(tn, np);
    const size_t items = (static_cast<size_t>(nwin) + tn.hist_lanes - 1) / tn.hist_lanes;
    if (items * item <= kMaxHistGroupPrivate) return 0;
    size_t g = 1;
    while (2 * g * item <= kMaxHistGroupPrivate && 2 * g <= size_t(kMaxTunedGroup)) g *= 2;
    return g;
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
  // The single-frame path's staging, kept across frames: its host vectors keep their capacity,
  // so a frame's results are read into memory already mapped. A fresh staging a frame faulted
  // in about 3.5 MB a 720x480 frame, 7-9 ms on the 2-core AVX-512 EPYC (docs/performance.md).
  Staging single;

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
    const Tuning& tn = k.tuning;
    k.prepare.arg(0, d_bgr).arg(1, w).arg(2, h).arg(3, pad).arg(4, pw).arg(5, d_grey).arg(6, d_bins);
    run(k.prepare, {static_cast<size_t>(pw + tn.prepare_pixels - 1) / tn.prepare_pixels, static_cast<size_t>(h)},
        {size_t(tn.prepare_wg_x), size_t(tn.prepare_wg_y)});
    mark(&StageTimes::prepare_ms);
    k.hist.arg(0, d_bins).arg(1, w).arg(2, st.grid.cols).arg(3, nwin).arg(4, d_hist_bins).arg(5, d_hist_counts).arg(6, d_hist_len).arg(7, d_labels);
    if (tn.hist_mem == 1)  // a work-group a window
      run(k.hist, {static_cast<size_t>(nwin) * tn.hist_local_wg}, {size_t(tn.hist_local_wg)});
    else  // hist_lanes windows a work-item
      run(k.hist, {static_cast<size_t>((nwin + tn.hist_lanes - 1) / tn.hist_lanes)}, {hist_group(tn, nwin)});
    mark(&StageTimes::hist_ms);
    const int t = params.gabor_dims();
    if (t > 0) {
      const int band = band_rows(h), need = gabor_rows_needed(h);
      const bool sums = block_sums(tn);
      const int mag_rows = sums ? need / gblock : h;  // a magnitude plane's rows, or its blocks
      for (size_t l = 0; l < passes.size(); ++l) {
        const auto& pass = passes[l];
        auto& [rows, cols] = k.gabor[l];
        for (int y0 = 0; y0 < need; y0 += band) {  // a band's row pass, then its column pass
          const int nout = std::min(band, need - y0);
          rows.arg(0, d_grey).arg(1, stride).arg(2, h).arg(3, pad).arg(4, pw).arg(5, pass.row_taps).arg(6, d_rows)
              .arg(7, y0).arg(8, nout + 2 * pass.radius).arg(9, plane_rows);
          run(rows, {static_cast<size_t>(stride / tn.gabor_vec), static_cast<size_t>(nout + 2 * pass.radius)},
              {size_t(tn.gabor_rows_wg_x), size_t(tn.gabor_rows_wg_y)});
          cols.arg(0, d_rows).arg(1, stride).arg(2, mag_rows).arg(3, pass.col_taps).arg(4, pass.out_index).arg(5, d_mag)
              .arg(6, y0).arg(7, nout).arg(8, plane_rows);
          const int per_item = sums ? gblock : tn.gabor_cols_rows;  // output rows a work-item
          run(cols, {static_cast<size_t>(stride / tn.gabor_vec), static_cast<size_t>((nout + per_item - 1) / per_item)},
              {size_t(tn.gabor_cols_wg_x), size_t(tn.gabor_cols_wg_y)});
        }
      }
      mark(&StageTimes::gabor_ms);
      if (tn.texture_rows > 0) {
        k.texture_rows.arg(0, d_mag).arg(1, stride).arg(2, mag_rows).arg(3, st.grid.rows).arg(4, st.grid.cols).arg(5, t)
            .arg(6, d_tex).arg(7, d_sums);
        // A work-group a work-item: a runtime's choice could put every row in one group, on one core.
        run(k.texture_rows, {static_cast<size_t>((st.grid.rows + tn.texture_rows - 1) / tn.texture_rows)}, {1});
      } else {
        k.column_sums.arg(0, d_mag).arg(1, stride).arg(2, mag_rows).arg(3, st.grid.rows).arg(4, d_sums);
        run(k.column_sums, {static_cast<size_t>(stride / tn.colsum_vec), static_cast<size_t>(st.grid.rows), static_cast<size_t>(t)},
            {size_t(tn.colsum_wg_x), 1, 1});
        k.texture.arg(0, d_sums).arg(1, stride).arg(2, st.grid.rows).arg(3, st.grid.cols).arg(4, nwin).arg(5, t).arg(6, d_tex);
        run(k.texture, {static_cast<size_t>(nwin)}, {size_t(tn.texture_wg)});
      }
      if (segments) {  // the windows that cross a segment's edge, over their kept pixels
        k.texture_masked.arg(0, d_mag).arg(1, stride).arg(2, w).arg(3, h).arg(4, st.grid.cols).arg(5, nwin).arg(6, t)
            .arg(7, d_labels).arg(8, d_tex);
        run(k.texture_masked, {static_cast<size_t>(nwin)}, {size_t(tn.texture_wg)});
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
    fs.texture_dims = params.gabor_dims();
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
    fs.texture.assign(st.tex.begin(), st.tex.end());  // st.tex keeps its capacity for the next frame
    if (params.gradient.kind != "none") append_gradient(out, grey_of(st.host));  // on the host: the scalar path's function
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

OclEngine::OclEngine(const FeatureParams& params, const ocl::DeviceInfo& device, const EngineTuning& tuning)
    : impl_(std::make_unique<Impl>(params, std::make_shared<ocl::Context>(device), tuning)) {}
OclEngine::OclEngine(const FeatureParams& params, std::shared_ptr<ocl::Context> ctx, const EngineTuning& tuning)
    : impl_(std::make_unique<Impl>(params, std::move(ctx), tuning)) {}
OclEngine::~OclEngine() = default;

FrameFeatures OclEngine::extract(const cv::Mat& bgr8, StageTimes* times) {
  util::Stopwatch clock;
  impl_->enqueue(bgr8, impl_->single, times);
  FrameFeatures f = impl_->collect(impl_->single);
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

const TuningLookup& OclEngine::tuning() const { return impl_->lookup; }
DeviceKey OclEngine::key(int width, int height) const { return impl_->key_for(frame_size_class(width, height)); }

std::string OclEngine::device_name() const {
  const auto& d = impl_->ctx.device();
  return "opencl:" + std::to_string(d.flat_index) + " (" + d.device_name + ")";
}

}  // namespace wmscene::features
