#include <algorithm>
#include <memory>

#include "features/ocl_engine.hpp"
#include "features/tuner.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"

namespace wmscene::features {

namespace {

const ocl::DeviceInfo& choose_device(const std::vector<ocl::DeviceInfo>& devs, int index) {
  if (devs.empty()) throw util::InputError("--tune: no OpenCL platform found");
  if (index >= 0) {
    if (index >= static_cast<int>(devs.size()))
      throw util::InputError("--device opencl:" + std::to_string(index) + ": there are only " + std::to_string(devs.size()) + " OpenCL devices");
    return devs[static_cast<size_t>(index)];
  }
  for (const auto& d : devs)
    if (d.type == "GPU") return d;
  return devs.front();
}

// The stage that judges a coordinate of the search (tuning_groups()).
double StageTimes::*judge(const std::string& group) {
  if (group.rfind("gabor", 0) == 0) return &StageTimes::gabor_ms;
  if (group.rfind("hist", 0) == 0) return &StageTimes::hist_ms;
  if (group == "prepare") return &StageTimes::prepare_ms;
  return &StageTimes::texture_ms;  // colsum, texture_wg
}

}  // namespace

TuneResult tune_engine(const TuneOptions& opt, const cv::Mat& frame) {
  util::Stopwatch clock;
  TuneResult res;
  const auto devs = ocl::list_devices();
  const ocl::DeviceInfo& dev = choose_device(devs, opt.device_index);
  auto ctx = std::make_shared<ocl::Context>(dev);
  res.key = DeviceKey{dev.platform_name, dev.device_name, dev.driver, frame_size_class(frame.cols, frame.rows),
                      dev.type == "CPU" ? host_cpu_id() : ""};
  const FeatureSet reference = extract_scalar(frame, opt.params).set;
  auto note = [&](const std::string& line) {
    res.log.push_back(line);
    util::log().debug("tune: {}", line);
  };

  // Verifies t on the frame (which also warms it up: work-group functions are compiled at
  // their first run), then times it: the median of each stage over the timing frames. false
  // (logged) when it fails to build, to run, or to agree with the scalar path.
  auto measure = [&](const Tuning& t, int frames, StageTimes& median) -> bool {
    ++res.tried;
    try {
      EngineTuning fixed;
      fixed.fixed = t;
      fixed.program_per_kernel = true;
      OclEngine engine(opt.params, ctx, fixed);
      const std::string diff = features_difference(engine.extract(frame, nullptr).set, reference);
      if (!diff.empty()) {
        ++res.rejected;
        note("rejected (differs from the scalar path: " + diff + "): " + t.str());
        return false;
      }
      std::vector<StageTimes> runs(static_cast<size_t>(frames));
      for (auto& r : runs) engine.extract(frame, &r);
      for (double StageTimes::*f : {&StageTimes::upload_ms, &StageTimes::prepare_ms, &StageTimes::hist_ms, &StageTimes::gabor_ms,
                                    &StageTimes::texture_ms, &StageTimes::download_ms, &StageTimes::total_ms}) {
        std::vector<double> v;
        for (const auto& r : runs) v.push_back(r.*f);
        median.*f = util::median(v);
      }
      return true;
    } catch (const std::exception& e) {
      ++res.rejected;
      std::string why = e.what();
      note("rejected (" + why.substr(0, why.find('\n')) + "): " + t.str());
      return false;
    }
  };

  Tuning best;
  StageTimes best_times;
  if (!measure(best, opt.timing_frames, best_times))
    throw util::Error("tune: the default tuning fails on " + dev.device_name + ": " + res.log.back());
  note("defaults: " + std::to_string(best_times.total_ms) + " ms a frame");
  for (const std::string& g : tuning_groups()) {
    const auto stage = judge(g);
    // The best so far, measured again beside this coordinate's candidates (the load drifts).
    if (StageTimes again; clock.seconds() <= opt.budget_s) {
      if (measure(best, opt.timing_frames, again)) best_times = again;
      --res.tried;  // not a new candidate
    }
    for (const Tuning& cand : tuning_candidates(g, best)) {
      if (cand == best) continue;
      if (clock.seconds() > opt.budget_s) {
        res.budget_exhausted = true;
        break;
      }
      StageTimes t;
      if (!measure(cand, opt.timing_frames, t)) continue;
      const bool better = t.*stage < 0.97 * (best_times.*stage);
      note(g + " " + std::to_string(t.*stage) + " ms" + (better ? " (best so far)" : "") + ": " + cand.str());
      if (better) best = cand, best_times = t;
    }
    if (res.budget_exhausted) {
      note("budget of " + std::to_string(opt.budget_s) + " s spent during " + g);
      break;
    }
  }
  // The best against the defaults on whole frames, interleaved so that both see the same load.
  std::vector<double> tuned_ms, default_ms;
  {
    EngineTuning a, b;
    a.fixed = best;
    b.fixed = Tuning{};
    OclEngine tuned(opt.params, ctx, a), plain(opt.params, ctx, b);
    tuned.extract(frame, nullptr);
    plain.extract(frame, nullptr);
    for (int i = 0; i < opt.final_frames; ++i) {
      util::Stopwatch c;
      tuned.extract(frame, nullptr);
      tuned_ms.push_back(c.ms());
      c.restart();
      plain.extract(frame, nullptr);
      default_ms.push_back(c.ms());
    }
  }
  res.tuned_ms = util::median(tuned_ms);
  res.default_ms = util::median(default_ms);
  if (!(res.tuned_ms < res.default_ms)) {
    note("the best found is not faster than the defaults on whole frames: defaults kept");
    best = Tuning{};
    res.tuned_ms = res.default_ms;
  }
  res.best = best;
  res.seconds = clock.seconds();
  if (!opt.file.empty()) {
    TuningEntry e;
    e.key = res.key;
    e.tuning = best;
    e.tuned_ms = res.tuned_ms;
    e.default_ms = res.default_ms;
    store_tuning(opt.file, e);
    note("stored in " + opt.file);
  }
  return res;
}

}  // namespace wmscene::features
