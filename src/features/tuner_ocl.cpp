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
  if (group == "gabor_sums") return &StageTimes::total_ms;  // moves work from the texture stage to the Gabor stage
  if (group.rfind("gabor", 0) == 0) return &StageTimes::gabor_ms;
  if (group.rfind("hist", 0) == 0) return &StageTimes::hist_ms;
  if (group == "prepare") return &StageTimes::prepare_ms;
  return &StageTimes::texture_ms;  // texture_rows, colsum, texture_wg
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

  // Builds t and verifies it on the frame (which also warms it up: work-group functions are
  // compiled at their first run); nullptr (logged) when it fails to build, to run, or to agree
  // with the scalar path.
  auto make = [&](const Tuning& t) -> std::unique_ptr<OclEngine> {
    ++res.tried;
    try {
      EngineTuning fixed;
      fixed.fixed = t;
      fixed.program_per_kernel = true;
      auto engine = std::make_unique<OclEngine>(opt.params, ctx, fixed);
      const std::string diff = features_difference(engine->extract(frame, nullptr).set, reference);
      if (diff.empty()) return engine;
      ++res.rejected;
      note("rejected (differs from the scalar path: " + diff + "): " + t.str());
    } catch (const std::exception& e) {
      ++res.rejected;
      std::string why = e.what();
      note("rejected (" + why.substr(0, why.find('\n')) + "): " + t.str());
    }
    return nullptr;
  };
  // Times engines a and b in turn, a frame each, for `frames` rounds (b first in every other
  // round), so that both see the same load: the median of each stage, and for stage `ratio_of`
  // the median over the rounds of b's time over a's. The machine's speed may change from one
  // round to the next (the family-26 EPYC's frame time wandered 21 -> 37 ms within a
  // coordinate): a round's two frames share it, so the ratio a round is what the candidate is
  // judged by.
  auto time_pair = [&](OclEngine& a, OclEngine& b, StageTimes& ma, StageTimes& mb, double StageTimes::*ratio_of) {
    std::vector<StageTimes> ra(static_cast<size_t>(opt.timing_frames)), rb(ra.size());
    for (size_t i = 0; i < ra.size(); ++i) {
      if (i % 2 == 0) a.extract(frame, &ra[i]), b.extract(frame, &rb[i]);
      else b.extract(frame, &rb[i]), a.extract(frame, &ra[i]);
    }
    for (double StageTimes::*f : {&StageTimes::upload_ms, &StageTimes::prepare_ms, &StageTimes::hist_ms, &StageTimes::gabor_ms,
                                  &StageTimes::texture_ms, &StageTimes::download_ms, &StageTimes::total_ms}) {
      std::vector<double> va, vb;
      for (size_t i = 0; i < ra.size(); ++i) va.push_back(ra[i].*f), vb.push_back(rb[i].*f);
      ma.*f = util::median(va), mb.*f = util::median(vb);
    }
    std::vector<double> ratio;
    for (size_t i = 0; i < ra.size(); ++i)
      ratio.push_back(ra[i].*ratio_of > 0 ? rb[i].*ratio_of / (ra[i].*ratio_of) : 1.0);
    return util::median(ratio);
  };

  Tuning best;
  std::unique_ptr<OclEngine> best_engine = make(best);
  if (!best_engine) throw util::Error("tune: the default tuning fails on " + dev.device_name + ": " + res.log.back());
  {
    StageTimes a, b;
    time_pair(*best_engine, *best_engine, a, b, &StageTimes::total_ms);
    note("defaults: " + std::to_string(a.total_ms) + " ms a frame");
  }
  for (const std::string& g : tuning_groups()) {
    const auto stage = judge(g);
    for (const Tuning& cand : tuning_candidates(g, best)) {
      if (cand == best) continue;
      if (clock.seconds() > opt.budget_s) {
        res.budget_exhausted = true;
        break;
      }
      auto engine = make(cand);
      if (!engine) continue;
      StageTimes tb, tc;  // the best so far and the candidate, in the same rounds
      const double ratio = time_pair(*best_engine, *engine, tb, tc, stage);
      const bool better = ratio < 0.97;
      note(g + " " + std::to_string(tc.*stage) + " ms against " + std::to_string(tb.*stage) + " (" + std::to_string(ratio) +
           " x a round)" + (better ? " (best so far)" : "") + ": " + cand.str());
      if (better) best = cand, best_engine = std::move(engine);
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
    for (int i = 0; i < opt.final_frames; ++i)
      for (int j = 0; j < 2; ++j) {  // each first in every other round
        const bool t = (i + j) % 2 == 0;
        util::Stopwatch c;
        (t ? tuned : plain).extract(frame, nullptr);
        (t ? tuned_ms : default_ms).push_back(c.ms());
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
