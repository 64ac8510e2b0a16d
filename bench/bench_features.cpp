// bench-features: per-stage median ms per frame of the scalar path, the OpenCL path and
// OpenCV filter2D applying the same 80 masks, on synthetic textured frames.
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "features/cli_options.hpp"
#include "features/extract.hpp"
#include "features/gabor.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "features/tuner.hpp"
#endif
#include "util/error.hpp"
#include "util/rng.hpp"
#include "util/timer.hpp"

using namespace wmscene;

namespace {

// A textured frame: blurred noise, bars at several orientations, flat colour patches.
cv::Mat make_frame(int w, int h, uint64_t seed) {
  util::Rng rng(seed);
  cv::Mat noise(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) noise.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(rng.below(256));
  cv::GaussianBlur(noise, noise, cv::Size(5, 5), 1.5);
  for (int i = 0; i < 12; ++i) {
    const cv::Point a(static_cast<int>(rng.below(w)), static_cast<int>(rng.below(h)));
    const cv::Point b(static_cast<int>(rng.below(w)), static_cast<int>(rng.below(h)));
    cv::line(noise, a, b, cv::Scalar(double(rng.below(256)), double(rng.below(256)), double(rng.below(256))), 3 + static_cast<int>(rng.below(8)));
  }
  return noise;
}

// Flops of the OpenCL route for one frame: rows (one FMA per row plane per tap, on H + 2r
// rows) and columns (2 FMA per complex output of theta 0 / pi/2, 4 per theta pair).
double opencl_gabor_flops(const features::GaborSet& set, int w, int h) {
  double flops = 0;
  const int nt = static_cast<int>(set.thetas.size());
  const bool has0 = true, has90 = nt % 2 == 0;  // sets I-III: 0 and pi/2 present
  const int npair = (nt - (has0 ? 1 : 0) - (has90 ? 1 : 0)) / 2;
  for (size_t l = 0; l < set.lambdas.size(); ++l) {
    const int r = set.radius(static_cast<int>(l)), taps = 2 * r + 1;
    const int row_planes = 2 * has0 + 2 * npair + has90;
    const int col_fma = 2 * has0 + 4 * npair + 2 * has90;
    flops += 2.0 * taps * row_planes * double(w) * (h + 2 * r);
    flops += 2.0 * taps * col_fma * double(w) * h;
  }
  return flops;
}

// CPU time of this process (all threads, user + system) in ms: a load-independent view of
// the work a path does, beside its wall time.
double cpu_ms() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e3;
}

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-features", [&] {
    CLI::App app{"Feature extraction benchmark: scalar vs OpenCL vs OpenCV filter2D"};
    int frames = 10, scalar_frames = 2, cv_frames = 3;
    std::string size = "720x480", device = "opencl", tune_file = features::default_tuning_path();
    bool json = false, tune = false;
    double tune_budget = 150;
    int start_cost = 0;
    std::vector<std::string> compare;
    app.add_option("--frames", frames, "frames for the OpenCL path")->check(CLI::Range(1, 100000));
    app.add_option("--scalar-frames", scalar_frames, "frames for the (slow) scalar path")->check(CLI::Range(0, 1000));
    app.add_option("--opencv-frames", cv_frames, "frames for OpenCV filter2D")->check(CLI::Range(0, 1000));
    app.add_option("--size", size, "frame size WxH");
    app.add_option("--device", device, "OpenCL device: opencl or opencl:N");
    app.add_flag("--json", json, "print one JSON object instead of the table");
    app.add_flag("--tune", tune,
                 "tune the OpenCL engine for this device and frame size (every candidate checked against the scalar "
                 "path first) and store the best in the user's tuning file ($XDG_CACHE_HOME/wmscene/feature-tuning.json)");
    app.add_option("--tune-budget", tune_budget, "--tune: wall-clock budget in seconds")->check(CLI::Range(1.0, 3600.0));
    app.add_option("--tune-file", tune_file, "--tune: the tuning file to write; without --tune: the one to read");
    app.add_option("--start-cost", start_cost, "also time R engine starts (construction + the first frame of --size) with "
                   "the tuning file's entry and with the defaults")->check(CLI::Range(0, 100));
    app.add_option("--compare", compare,
                   "time these tuning files' entries for the device (\"defaults\": the default tuning; \"shipped\": the "
                   "shipped table's entry) frame by frame in turn, so that all see the same load (OpenCV filter2D in the "
                   "first --opencv-frames rounds); one row each")
        ->delimiter(',');
    features::FeatureParams params;
    features::add_segment_options(app, params);  // segment-aware windows: the segmentation counts in the upload stage
    features::add_gradient_options(app, params);  // the gradient block: on the host, in the total
    features::add_colour_norm_option(app, params);  // on the host: counts in the upload stage
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "bench-features", rc)) return rc;
    int w = 0, h = 0;
    if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 15 || h < 15 || w > 8192 || h > 8192)
      throw util::InputError("--size: '" + size + "' is not WxH with 15..8192");
    params.Check();
    const features::DeviceSpec spec = features::DeviceSpec::parse(device);
    if (tune) {
#ifdef WMSCENE_HAVE_OPENCL
      features::TuneOptions opt;
      opt.params = params;
      opt.device_index = spec.index;
      opt.budget_s = tune_budget;
      opt.file = tune_file;
      const auto r = features::tune_engine(opt, make_frame(w, h, 100));
      nlohmann::json j = {{"device", r.key.str()}, {"tuning", r.best.str()}, {"default_ms", r.default_ms}, {"tuned_ms", r.tuned_ms},
                          {"candidates", r.tried}, {"rejected", r.rejected}, {"budget_exhausted", r.budget_exhausted},
                          {"seconds", r.seconds}, {"file", tune_file}, {"search", r.log}};
      if (json) {
        std::cout << j.dump() << "\n";
      } else {
        for (const auto& line : r.log) std::printf("  %s\n", line.c_str());
        std::printf("bench-features --tune: %s\n  best %s\n  %.1f ms a frame tuned, %.1f ms with the defaults; %d candidates (%d rejected) in %.0f s%s\n",
                    r.key.str().c_str(), r.best.str().c_str(), r.tuned_ms, r.default_ms, r.tried, r.rejected, r.seconds,
                    r.budget_exhausted ? " (budget spent)" : "");
      }
      return 0;
#else
      throw util::InputError("--tune: this build has no OpenCL");
#endif
    }
    features::EngineTuning engine_tuning;
    engine_tuning.file = tune_file;
    std::vector<cv::Mat> input;
    for (int i = 0; i < std::max({frames, scalar_frames, cv_frames}); ++i) input.push_back(make_frame(w, h, 100 + i));

    // Scalar path.
    std::vector<double> scalar;
    for (int i = 0; i < scalar_frames; ++i) {
      util::Stopwatch c;
      features::extract_scalar(input[i], params);
      scalar.push_back(c.ms());
    }
    // OpenCV filter2D with the 80 real masks (2 threads), magnitudes not included.
    features::GaborBank bank(params.gabor());
    std::vector<cv::Mat> masks;
    for (int k = 0; k < bank.size(); ++k)
      for (int which = 0; which < 2; ++which) {
        cv::Mat m;
        bank.mask(k, which).convertTo(m, CV_32F);
        masks.push_back(m);
      }
    std::vector<double> cvt;
    auto time_opencv = [&](const cv::Mat& frame) {
      cv::Mat grey, out;
      cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
      grey.convertTo(grey, CV_32F, 1.0 / 255);
      util::Stopwatch c;
      for (const auto& m : masks) cv::filter2D(grey, out, CV_32F, m, cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
      cvt.push_back(c.ms());
    };
    if (compare.empty())
      for (int i = 0; i < cv_frames; ++i) time_opencv(input[i]);
    // OpenCL path: warm-up (program build), per-stage times, then batch throughput.
    // Engine starts: construction (tuning looked up, programs built) + the first frame.
    std::vector<double> start_ms[2], construct_ms[2];  // [0] tuned (the file's entry), [1] the defaults
    for (int i = 0; i < start_cost; ++i) {
      features::EngineTuning plain;
      plain.fixed = features::Tuning{};
      for (int which = 0; which < 2; ++which) {
        util::Stopwatch c;
        features::Extractor e(params, spec, which == 0 ? engine_tuning : plain);
        construct_ms[which].push_back(c.ms());
        e.extract(input[0]);
        start_ms[which].push_back(c.ms());
      }
    }
    if (!compare.empty()) {  // the tunings in turn, a frame each, --frames rounds
      std::vector<std::unique_ptr<features::Extractor>> engines;
      for (const auto& f : compare) {
        features::EngineTuning t;
        if (f == "defaults") t.fixed = features::Tuning{};
        else if (f == "shipped") t.file = "";  // the shipped table's entry for the device, else the defaults
        else if (!std::filesystem::is_regular_file(f)) throw util::InputError("--compare: '" + f + "' is not a tuning file (nor defaults, shipped)");
        else t.file = f;
        engines.push_back(std::make_unique<features::Extractor>(params, spec, t));
        engines.back()->extract(input[0]);  // builds its programs
      }
      std::vector<std::vector<double>> total(engines.size()), gabor(engines.size()), hist(engines.size()), tex(engines.size()),
          prep(engines.size());
      for (int i = 0; i < frames; ++i) {
        if (i < cv_frames) time_opencv(input[i]);  // the peer in the same rounds: the same load
        for (size_t n = 0; n < engines.size(); ++n) {  // each round starts at the next one: no engine always follows the peer
          const size_t e = (n + i) % engines.size();
          engines[e]->extract(input[i]);
          const auto& t = engines[e]->last_times();
          total[e].push_back(t.total_ms), gabor[e].push_back(t.gabor_ms), hist[e].push_back(t.hist_ms);
          tex[e].push_back(t.texture_ms), prep[e].push_back(t.prepare_ms);
        }
      }
      const double cv_ms = util::median(cvt);
      nlohmann::json rows = nlohmann::json::array();
      for (size_t e = 0; e < engines.size(); ++e) {
        const double ms = util::median(total[e]);
        rows.push_back({{"tuning", compare[e]}, {"source", engines[e]->tuning_source()}, {"ms", ms},
                        {"ms_vs_first", ms / util::median(total[0])}, {"speedup_vs_opencv", cv_frames ? cv_ms / ms : 0.0},
                        {"stages_ms", {{"prepare", util::median(prep[e])}, {"histograms", util::median(hist[e])},
                                       {"gabor", util::median(gabor[e])}, {"window_texture", util::median(tex[e])}}}});
      }
      nlohmann::json j = {{"size", size}, {"device", engines[0]->device_name()}, {"frames", frames}, {"opencv_filter2d_ms", cv_ms},
                          {"compare", rows}};
      if (json) {
        std::cout << j.dump() << "\n";
      } else {
        std::printf("bench-features --compare: %s frames, device %s, %d rounds; OpenCV filter2D %.1f ms\n", size.c_str(),
                    engines[0]->device_name().c_str(), frames, cv_ms);
        for (const auto& r : rows)
          std::printf("  %-40s (%s) %8.2f ms a frame (%.3f x the first)  %5.1fx OpenCV  gabor %.2f  histograms %.2f  texture %.2f  prepare %.2f\n",
                      r["tuning"].get<std::string>().c_str(), r["source"].get<std::string>().c_str(), r["ms"].get<double>(), r["ms_vs_first"].get<double>(),
                      r["speedup_vs_opencv"].get<double>(), r["stages_ms"]["gabor"].get<double>(),
                      r["stages_ms"]["histograms"].get<double>(), r["stages_ms"]["window_texture"].get<double>(),
                      r["stages_ms"]["prepare"].get<double>());
      }
      return 0;
    }
    features::Extractor ex(params, spec, engine_tuning);
    ex.extract(input[0]);
    std::vector<double> total, up, prep, hist, gabor, tex, down;
    const double cpu0 = cpu_ms();
    for (int i = 0; i < frames; ++i) {
      ex.extract(input[i]);
      const auto& t = ex.last_times();
      total.push_back(t.total_ms);
      up.push_back(t.upload_ms);
      prep.push_back(t.prepare_ms);
      hist.push_back(t.hist_ms);
      gabor.push_back(t.gabor_ms);
      tex.push_back(t.texture_ms);
      down.push_back(t.download_ms);
    }
    const double opencl_cpu_ms = (cpu_ms() - cpu0) / frames;
    util::Stopwatch bc;
    ex.extract_batch(std::vector<cv::Mat>(input.begin(), input.begin() + frames));
    const double batch_ms = bc.ms() / frames;
    const double opencl_ms = std::min(util::median(total), batch_ms);
    const double gflops = opencl_gabor_flops(params.gabor(), w, h) / (util::median(gabor) * 1e6);
    const double scalar_ms = util::median(scalar), cv_ms = util::median(cvt);

    nlohmann::json j = {
        {"size", size}, {"device", ex.device_name()}, {"tuning", ex.tuning_source()}, {"frames", frames},
        {"scalar_ms", scalar_ms}, {"opencl_ms", opencl_ms}, {"opencl_single_frame_ms", util::median(total)},
        {"opencl_batch_ms_per_frame", batch_ms}, {"opencv_filter2d_ms", cv_ms},
        {"speedup_vs_scalar", scalar_frames ? scalar_ms / opencl_ms : 0.0},
        {"speedup_vs_opencv", cv_frames ? cv_ms / opencl_ms : 0.0}, {"gflops_opencl", gflops}, {"opencl_cpu_ms_per_frame", opencl_cpu_ms},
        {"gabor_gflop_per_frame", opencl_gabor_flops(params.gabor(), w, h) / 1e9},
        {"stages_ms", {{"upload", util::median(up)}, {"prepare", util::median(prep)}, {"histograms", util::median(hist)},
                       {"gabor", util::median(gabor)}, {"window_texture", util::median(tex)}, {"download", util::median(down)}}}};
    if (start_cost > 0)
      j["start_ms"] = {{"tuned", util::median(start_ms[0])}, {"default", util::median(start_ms[1])},
                       {"construct_tuned", util::median(construct_ms[0])}, {"construct_default", util::median(construct_ms[1])},
                       {"runs", start_cost}};
    if (json) {
      std::cout << j.dump() << "\n";
      return 0;
    }
    std::printf("bench-features: %s frames, %s, Gabor set I, N=15 M=10, device %s, tuning %s\n", size.c_str(), "synthetic textured",
                ex.device_name().c_str(), ex.tuning_source().c_str());
    if (start_cost > 0)
      std::printf("engine start, construction + first frame (median of %d): %.1f ms with the tuning lookup, %.1f ms with the "
                  "defaults (construction alone %.1f / %.1f ms)\n", start_cost, util::median(start_ms[0]), util::median(start_ms[1]),
                  util::median(construct_ms[0]), util::median(construct_ms[1]));
    std::printf("%-44s %10s\n", "path (median ms per frame)", "ms");
    std::printf("%-44s %10.1f   (%d frames)\n", "scalar path (full features, 1 thread)", scalar_ms, scalar_frames);
    std::printf("%-44s %10.1f   (%d frames)\n", "OpenCV filter2D, 80 masks only", cv_ms, cv_frames);
    std::printf("%-44s %10.1f\n", "OpenCL full features, one frame at a time", util::median(total));
    std::printf("%-44s %10.1f\n", "OpenCL full features, batch, per frame", batch_ms);
    std::printf("%-44s %10.1f\n", "OpenCL CPU time per frame (all threads)", opencl_cpu_ms);
    std::printf("  stages: upload %.2f  prepare %.2f  histograms %.2f  gabor %.2f  window texture %.2f  download %.2f\n",
                util::median(up), util::median(prep), util::median(hist), util::median(gabor), util::median(tex), util::median(down));
    std::printf("speed-up vs scalar %.1fx, vs OpenCV filter2D %.1fx; Gabor %.2f GFLOP/frame at %.1f GFLOP/s\n",
                scalar_frames ? scalar_ms / opencl_ms : 0.0, cv_frames ? cv_ms / opencl_ms : 0.0,
                opencl_gabor_flops(params.gabor(), w, h) / 1e9, gflops);
    return 0;
  });
}
