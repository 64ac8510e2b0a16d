#include "sim/presets.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/progress.hpp"
#include "util/rng.hpp"

namespace wmscene::sim {

namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr int kJpegQuality = 90;
constexpr int kMaxTries = 5000;
// Minimum pixel fractions for a landmark a frame is chosen to show (stricter than the
// any-pixel rule of the labels, so that 15 x 15 windows see it).
constexpr double kTargetStripeLower = 0.02;  // exp2/exp3 targets: stripe in the lower half
constexpr double kShownStripe = 0.01;        // exp4: stripe anywhere
constexpr double kShownWindow = 0.002;       // exp4: window
constexpr double kShownBall = 0.002;         // exp3: ball

std::string stem_of(const std::string& prefix, size_t i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "_%04zu", i);
  return prefix + buf;
}

double frac(const MaskStats& s, ClassId id) { return double(s.count(id)) / double(s.total); }

Hallway base_hallway() {
  Hallway::Options o;  // the same building for every preset and seed
  return Hallway(o);
}

// The revisit preset's building: the base hallway with a red door in the right wall (before
// the first stripe) and a notice board in the left wall (between the stripes).
Hallway revisit_hallway() {
  Hallway::Options o;
  o.door.present = true;
  o.door.x = 7.0;
  o.door.side = -1;
  o.poster.present = true;
  o.poster.x = 15.0;
  o.poster.side = +1;
  return Hallway(o);
}

bool camera_clear_of_ball(const CameraPose& p, const Ball& b) {
  if (!b.present) return true;
  return std::hypot(p.x - b.x, p.y - b.y) > b.radius + 0.35;
}

// A ball on the floor somewhere in front of the camera.
Ball ball_in_view(const Hallway& hw, const CameraPose& p, const RenderOptions& ro, util::Rng& rng) {
  const auto& o = hw.options();
  Ball b;
  b.present = true;
  const double dist = rng.uniform(1.7, 4.5);
  const double a = (p.heading_deg + rng.uniform(-0.55, 0.55) * ro.hfov_deg / 2) * kPi / 180;
  const double lim_y = o.width / 2 - b.radius - 0.03;
  b.x = std::clamp(p.x + dist * std::cos(a), b.radius + 0.05, o.length - b.radius - 0.05);
  b.y = std::clamp(p.y + dist * std::sin(a), -lim_y, lim_y);
  return b;
}

struct Candidate {
  CameraPose pose;
  Ball ball;
};

// Draws candidates until accept(mask statistics) holds.
PresetFrame find_frame(const PresetPlan& plan, util::Rng& rng,
                       const std::function<Candidate(util::Rng&)>& sample,
                       const std::function<bool(const MaskStats&)>& accept,
                       const std::string& what) {
  for (int i = 0; i < kMaxTries; ++i) {
    Candidate c = sample(rng);
    if (!camera_clear_of_ball(c.pose, c.ball)) continue;
    const MaskStats s = mask_stats(render_mask(plan.hallway.with_ball(c.ball), c.pose, plan.render));
    if (!accept(s)) continue;
    PresetFrame f;
    f.pose = c.pose;
    f.ball = c.ball;
    return f;
  }
  throw util::Error("preset " + plan.name + ": found no pose for a " + what + " frame in " +
                    std::to_string(kMaxTries) + " tries (is --size too small?)");
}

CameraPose pose_at(double x, double y, double heading, double pitch) {
  CameraPose p;
  p.x = x, p.y = y, p.heading_deg = heading, p.pitch_deg = pitch;
  return p;
}

// Close to a stripe, looking at it: dir +1 faces the window end, -1 the dark end.
CameraPose near_stripe(const Hallway& hw, util::Rng& rng, int dir, double dmin, double dmax,
                       double heading_jitter) {
  const auto span = hw.stripe_span(rng.below(hw.stripe_count()));
  const double d = rng.uniform(dmin, dmax);
  const double x = dir > 0 ? span.first - d : span.second + d;
  const double heading = (dir > 0 ? 0.0 : 180.0) + rng.uniform(-heading_jitter, heading_jitter);
  return pose_at(std::clamp(x, 0.3, hw.options().length - 0.3), rng.uniform(-0.7, 0.7), heading,
                 rng.uniform(-13, -5));
}

// Indices 0..n-1 of which exactly k are chosen (Fisher-Yates with util::Rng).
std::vector<bool> choose(size_t n, size_t k, util::Rng& rng) {
  std::vector<size_t> idx(n);
  for (size_t i = 0; i < n; ++i) idx[i] = i;
  for (size_t i = n; i > 1; --i) std::swap(idx[i - 1], idx[rng.below(i)]);
  std::vector<bool> out(n, false);
  for (size_t i = 0; i < k; ++i) out[idx[i]] = true;
  return out;
}

// exp2 / exp3: 40 targets (stripe clearly in the foreground) + 40 non-targets (no stripe
// pixel), interleaved: even frames are targets. exp3 adds the ball to exactly 32 targets and 8
// non-targets.
void plan_exp23(PresetPlan& plan, util::Rng& rng, bool with_ball) {
  const Hallway& hw = plan.hallway;
  const double length = hw.options().length;
  const size_t n = 40;
  const auto ball_t = choose(n, with_ball ? 32 : 0, rng);
  const auto ball_n = choose(n, with_ball ? 8 : 0, rng);
  PresetSet set;
  for (size_t i = 0; i < n; ++i) {
    for (int target = 1; target >= 0; --target) {
      const bool ball = target ? ball_t[i] : ball_n[i];
      auto sample = [&](util::Rng& r) {
        Candidate c;
        if (target) {
          c.pose = near_stripe(hw, r, r.bernoulli(0.5) ? 1 : -1, 1.0, 3.0, 15);
        } else {
          const double heading = (r.bernoulli(0.5) ? 0.0 : 180.0) + r.uniform(-20, 20);
          c.pose = pose_at(r.uniform(1.5, length - 2.5), r.uniform(-0.8, 0.8), heading,
                           r.uniform(-13, -3));
        }
        if (ball) c.ball = ball_in_view(hw, c.pose, plan.render, r);
        return c;
      };
      auto accept = [&](const MaskStats& s) {
        if (ball && frac(s, ClassId::GreenBall) < kShownBall) return false;
        if (!ball && s.count(ClassId::GreenBall) > 0) return false;
        return target ? double(s.stripe_lower) >= kTargetStripeLower * double(s.total)
                      : s.count(ClassId::BlackStripe) == 0;
      };
      PresetFrame f = find_frame(plan, rng, sample, accept, target ? "target" : "non-target");
      f.target = target;
      set.frames.push_back(f);
    }
  }
  plan.sets.push_back(set);
}

// exp4: 40 targets facing the window end with a stripe and the window in view, 40 non-targets
// without that combination (in turn: stripe without window, window without stripe, neither).
// Interleaved: even frames are targets.
void plan_exp4(PresetPlan& plan, util::Rng& rng) {
  const Hallway& hw = plan.hallway;
  const double length = hw.options().length;
  const double past_last = hw.stripe_span(hw.stripe_count() - 1).second;
  PresetSet set;
  for (size_t i = 0; i < 40; ++i) {
    {
      auto sample = [&](util::Rng& r) { return Candidate{near_stripe(hw, r, 1, 1.0, 5.0, 10), {}}; };
      auto accept = [&](const MaskStats& s) {
        return frac(s, ClassId::BlackStripe) >= kShownStripe &&
               frac(s, ClassId::LightWindow) >= kShownWindow;
      };
      PresetFrame f = find_frame(plan, rng, sample, accept, "target");
      f.target = true;
      set.frames.push_back(f);
    }
    const int kind = static_cast<int>(i % 3);
    std::function<Candidate(util::Rng&)> sample;
    std::function<bool(const MaskStats&)> accept;
    if (kind == 0) {  // stripe, no window: near a stripe, facing the dark end
      sample = [&](util::Rng& r) { return Candidate{near_stripe(hw, r, -1, 1.0, 5.0, 15), {}}; };
      accept = [](const MaskStats& s) {
        return frac(s, ClassId::BlackStripe) >= kShownStripe && s.count(ClassId::LightWindow) == 0;
      };
    } else if (kind == 1) {  // window, no stripe: past the last stripe, facing the window end
      sample = [&](util::Rng& r) {
        return Candidate{pose_at(r.uniform(past_last + 0.2, length - 4.0), r.uniform(-0.7, 0.7),
                                 r.uniform(-12, 12), r.uniform(-10, -3)),
                         {}};
      };
      accept = [](const MaskStats& s) {
        return frac(s, ClassId::LightWindow) >= kShownWindow && s.count(ClassId::BlackStripe) == 0;
      };
    } else {  // neither: facing the dark end or a side wall
      sample = [&](util::Rng& r) {
        const double heading = r.bernoulli(0.3) ? (r.bernoulli(0.5) ? 1 : -1) * r.uniform(35, 70)
                                                : 180.0 + r.uniform(-25, 25);
        return Candidate{pose_at(r.uniform(1.5, length - 2.5), r.uniform(-0.7, 0.7), heading,
                                 r.uniform(-13, -3)),
                         {}};
      };
      accept = [](const MaskStats& s) {
        return s.count(ClassId::BlackStripe) == 0 && s.count(ClassId::LightWindow) == 0;
      };
    }
    PresetFrame f = find_frame(plan, rng, sample, accept, "non-target");
    f.target = false;
    set.frames.push_back(f);
  }
  plan.sets.push_back(set);
}

// percepts: frames spread along the corridor, mostly facing the window end; the ball lies in
// the corridor. 20 training and 9 test frames at different positions.
void plan_percepts(PresetPlan& plan, util::Rng& rng) {
  const double length = plan.hallway.options().length;
  Ball ball;
  ball.present = true;
  ball.x = 13.0, ball.y = 0.55;
  const struct {
    const char* folder;
    size_t n;
    double x0;
    int dark_every;
  } parts[] = {{"train", 20, 1.2, 4}, {"test", 9, 2.0, 3}};
  for (const auto& part : parts) {
    PresetSet set;
    set.folder = part.folder;
    for (size_t i = 0; i < part.n; ++i) {
      const double step = (length - 2 * part.x0) / double(part.n - 1);
      const bool dark = i % part.dark_every == size_t(part.dark_every - 1);
      PresetFrame f;
      f.pose = pose_at(part.x0 + step * double(i) + rng.uniform(-0.3, 0.3), rng.uniform(-0.6, 0.6),
                       (dark ? 180.0 : 0.0) + rng.uniform(-10, 10), rng.uniform(-12, -4));
      if (!camera_clear_of_ball(f.pose, ball)) f.pose.y = ball.y > 0 ? -0.5 : 0.5;
      f.ball = ball;
      f.stem = stem_of(part.folder, i);
      set.frames.push_back(f);
    }
    plan.sets.push_back(set);
  }
}

// drive: dark end -> window end (140 frames), turn around (20), back (140); smooth wobble of
// heading and position, a slowly drifting exposure; the ball lies by the right wall.
void plan_drive(PresetPlan& plan, util::Rng& rng) {
  const double length = plan.hallway.options().length;
  const double x_start = 1.5, x_turn = length - 2.0;
  Ball ball;
  ball.present = true;
  ball.x = 14.0, ball.y = -0.75;
  const double ph1 = rng.uniform(0, 2 * kPi), ph2 = rng.uniform(0, 2 * kPi);
  const double ph3 = rng.uniform(0, 2 * kPi);
  double drift = 0.0;
  PresetSet set;
  for (int k = 0; k < 300; ++k) {
    double x, heading;
    if (k < 140) {
      x = x_start + (x_turn - x_start) * k / 139.0;
      heading = 0.0;
    } else if (k < 160) {
      const double u = (k - 139) / 21.0;
      x = x_turn;
      heading = 180.0 * u * u * (3 - 2 * u);
    } else {
      x = x_turn - (x_turn - x_start) * (k - 160) / 139.0;
      heading = 180.0;
    }
    const double wobble = k < 140 || k >= 160 ? 1.0 : 0.0;
    PresetFrame f;
    f.pose = pose_at(x, 0.3 * std::sin(2 * kPi * k / 110.0 + ph1) * wobble,
                     heading + wobble * (3.0 * std::sin(2 * kPi * k / 70.0 + ph2) + 0.5 * rng.normal()),
                     -7.0 + 1.0 * std::sin(2 * kPi * k / 45.0 + ph3) + 0.3 * rng.normal());
    drift = 0.92 * drift + 0.08 * rng.normal() * 2.5;
    f.gain = std::exp(0.12 * drift);
    f.ball = ball;
    set.frames.push_back(f);
  }
  plan.sets.push_back(set);
}

// revisit: two passes of 40 frames (20 towards the window end, 20 back) along the corridor.
// Pass 1 drives within 0.05 m of the centre line in the default lighting, the ball by the left
// wall. Pass 2 takes poses half a step further on (between pass 1's), keeps 0.25-0.35 m to the
// robot's right, with more heading and pitch jitter, darker and warmer light, more falloff,
// vignetting and noise, and the ball elsewhere by the right wall. Each of those three changes
// (light, pose, ball) can be left out (RevisitChanges), pass 2 then following pass 1's rule for
// it. A pass is drawn again (up to kRevisitTries times) until every place has at least
// kRevisitMinFrames targets and scored non-targets.
constexpr int kRevisitTries = 50;
constexpr int kRevisitPerLeg = 20;
constexpr size_t kRevisitMinFrames = 3;

void plan_revisit(PresetPlan& plan, util::Rng& rng, const RevisitChanges& changes) {
  const Hallway& hw = plan.hallway;
  const double x0 = 1.5, x1 = hw.options().length - 2.0;
  plan.places = revisit_places();
  for (int pass = 1; pass <= 2; ++pass) {
    PresetSet set;
    set.folder = "pass" + std::to_string(pass);
    for (int attempt = 0;; ++attempt) {
      if (attempt == kRevisitTries)
        throw util::Error("preset revisit: found no " + set.folder + " with at least " +
                          std::to_string(kRevisitMinFrames) + " targets and non-targets per place in " +
                          std::to_string(kRevisitTries) + " tries (is --size too small?)");
      set.frames.clear();
      RenderOptions ro = plan.render;
      double gain = 1.0, offset = 0.0;
      Ball ball;
      ball.present = true;
      const bool c_light = pass == 2 && changes.light;
      const bool c_pose = pass == 2 && changes.pose;
      const bool c_ball = pass == 2 && changes.ball;
      if (c_light) {
        gain = rng.uniform(0.70, 0.82);
        ro.tint = {rng.uniform(0.86, 0.93), 1.0, rng.uniform(1.05, 1.12)};
        ro.falloff = rng.uniform(0.035, 0.05);
        ro.vignette = 0.35;
        ro.noise_sigma = rng.uniform(4.5, 5.5);
        ro.gain_jitter = 0.08;
      } else {
        ro.gain_jitter = 0.06;
      }
      if (c_ball) ball.x = rng.uniform(17.0, 19.5), ball.y = -0.95;
      else ball.x = rng.uniform(10.5, 12.5), ball.y = 0.95;
      if (c_pose) offset = rng.uniform(0.25, 0.35);
      const double ph0 = rng.uniform(0, 2 * kPi), ph1 = rng.uniform(0, 2 * kPi);
      const double ph2 = rng.uniform(0, 2 * kPi);
      for (int leg = 0; leg < 2; ++leg)
        for (int k = 0; k < kRevisitPerLeg; ++k) {
          const int i = leg * kRevisitPerLeg + k;
          // With the pose change, pass 2 lies half a step further on (between pass 1's poses).
          const double step = (x1 - x0) / (kRevisitPerLeg - 1);
          const double along = step * (k + (c_pose ? 0.5 : 0.0)) + rng.uniform(-0.15, 0.15);
          const double x = leg == 0 ? x0 + along : x1 - along;
          const double right = leg == 0 ? -1.0 : 1.0;  // the robot's right, as y
          const double y = right * offset + 0.05 * std::sin(2 * kPi * i / 11.0 + ph0);
          const double jitter = c_pose ? 2.0 * std::sin(2 * kPi * i / 7.0 + ph1) + rng.uniform(-3.0, 3.0)
                                       : 1.5 * std::sin(2 * kPi * i / 7.0 + ph1) + 0.3 * rng.normal();
          const double pitch = (c_pose ? -6.0 : -7.0) + 0.8 * std::sin(2 * kPi * i / 9.0 + ph2) +
                               (c_pose ? rng.uniform(-1.0, 1.0) : 0.0);
          PresetFrame f;
          f.pose = pose_at(x, y, (leg == 0 ? 0.0 : 180.0) + jitter, pitch);
          f.ball = ball;
          f.gain = gain;
          f.render = ro;
          f.stem = stem_of(set.folder, size_t(i));
          set.frames.push_back(f);
        }
      // Labels from the masks at the requested size.
      std::vector<size_t> targets(plan.places.size(), 0), others(plan.places.size(), 0);
      bool clear = true;
      for (auto& f : set.frames) {
        clear = clear && camera_clear_of_ball(f.pose, f.ball);
        const MaskStats s = mask_stats(render_mask(hw.with_ball(f.ball), f.pose, plan.render));
        const PlaceLabels l = place_labels(hw, f.pose, s, plan.places);
        f.places = l.target;
        f.margin = l.margin;
        if (f.margin) continue;
        for (size_t p = 0; p < plan.places.size(); ++p) ++(l.target[p] ? targets[p] : others[p]);
      }
      bool enough = clear;
      for (size_t p = 0; p < plan.places.size(); ++p)
        enough = enough && targets[p] >= kRevisitMinFrames && others[p] >= kRevisitMinFrames;
      if (enough) break;
      util::log().debug("make-hallway: revisit {} try {} rejected", set.folder, attempt + 1);
    }
    plan.sets.push_back(set);
  }
}

// labels.csv and other small text files, written whole.
void write_text(const std::string& path, const std::string& text) {
  util::AtomicFile file(path);
  {
    std::ofstream out(file.temp_path(), std::ios::binary);
    out << text;
    out.close();
    if (!out) throw util::Error(path + ": cannot write");
  }
  file.commit();
}

void write_bytes(const std::string& path, const std::vector<uchar>& bytes) {
  util::AtomicFile file(path);
  {
    std::ofstream out(file.temp_path(), std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.close();
    if (!out) throw util::Error(path + ": cannot write");
  }
  file.commit();
}

std::string fmt(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

const std::vector<std::string>& preset_names() {
  static const std::vector<std::string> names = {"percepts", "exp2", "exp3", "exp4", "drive",
                                                 "revisit"};
  return names;
}

const std::vector<PlaceRule>& revisit_places() {
  static const std::vector<PlaceRule> rules = {
      {"door", ClassId::Door, 0.012, 0.004, 7.0, 2.0},
      {"poster", ClassId::Poster, 0.012, 0.004, 7.0, 2.0},
      {"window_end", ClassId::LightWindow, 0.025, 0.018, 10.0, 2.0},
  };
  return rules;
}

cv::Point2d landmark_position(const Hallway& hallway, ClassId landmark) {
  const auto& o = hallway.options();
  switch (landmark) {
    case ClassId::Door:
      util::require(o.door.present, "landmark", "the hallway has no door");
      return {o.door.x, o.door.side * o.width / 2};
    case ClassId::Poster:
      util::require(o.poster.present, "landmark", "the hallway has no poster");
      return {o.poster.x, o.poster.side * o.width / 2};
    case ClassId::LightWindow:
      return {o.length, 0.0};
    default:
      throw util::InputError("landmark: " + class_name(landmark) + " is not a landmark class");
  }
}

PlaceLabels place_labels(const Hallway& hallway, const CameraPose& pose, const MaskStats& stats,
                         const std::vector<PlaceRule>& rules) {
  PlaceLabels l;
  for (const auto& r : rules) {
    const cv::Point2d at = landmark_position(hallway, r.landmark);
    const double share = frac(stats, r.landmark);
    const double dist = std::hypot(pose.x - at.x, pose.y - at.y);
    const bool target = share >= r.target_share && dist <= r.max_distance;
    l.target.push_back(target);
    // On the edge: nearly big enough and nearly close enough, or near but only partly in view.
    const bool nearly = share >= r.margin_share && dist <= r.max_distance + r.margin_distance;
    const bool partly = share > 0 && dist <= r.max_distance;
    l.margin = l.margin || (!target && (nearly || partly));
    l.share.push_back(share);
    l.distance.push_back(dist);
  }
  return l;
}

RevisitChanges RevisitChanges::parse(const std::string& text, const std::string& where) {
  RevisitChanges c;
  if (text == "all") return c;
  c.light = c.pose = c.ball = false;
  if (text == "none") return c;
  std::stringstream in(text);
  std::string item;
  bool any = false;
  while (std::getline(in, item, ',')) {
    bool* flag = item == "light" ? &c.light : item == "pose" ? &c.pose : item == "ball" ? &c.ball : nullptr;
    if (!flag)
      throw util::InputError(where + ": unknown change '" + item +
                             "' (valid: all, none, or a comma-separated subset of light, pose, ball)");
    if (*flag) throw util::InputError(where + ": '" + item + "' given twice");
    *flag = any = true;
  }
  if (!any || text.back() == ',')
    throw util::InputError(where + ": '" + text + "' names no change (valid: all, none, light, pose, ball)");
  return c;
}

std::string RevisitChanges::str() const {
  if (all()) return "all";
  std::string s;
  if (light) s += "light";
  if (pose) s += std::string(s.empty() ? "" : ",") + "pose";
  if (ball) s += std::string(s.empty() ? "" : ",") + "ball";
  return s.empty() ? "none" : s;
}

PresetPlan plan_preset(const std::string& name, uint64_t seed, cv::Size size, const RevisitChanges& changes) {
  if (std::find(preset_names().begin(), preset_names().end(), name) == preset_names().end()) {
    std::string list;
    for (const auto& n : preset_names()) list += (list.empty() ? "" : ", ") + n;
    throw util::InputError("--preset: unknown preset '" + name + "' (valid: " + list + ")");
  }
  if (name != "revisit" && !changes.all())
    throw util::InputError("--revisit-changes: only the revisit preset has a second pass (preset " + name + ")");
  PresetPlan plan{name, name == "revisit" ? revisit_hallway() : base_hallway(), RenderOptions{},
                  {}, name == "drive", {}};
  plan.render.size = size;
  plan.render.Check();
  // Separate streams per preset name, so that presets with the same seed differ.
  uint64_t h = seed;
  for (char c : name) h = h * 1099511628211ULL + static_cast<unsigned char>(c);
  util::Rng rng(h);
  if (name == "percepts") plan_percepts(plan, rng);
  else if (name == "exp2") plan_exp23(plan, rng, false);
  else if (name == "exp3") plan_exp23(plan, rng, true);
  else if (name == "exp4") plan_exp4(plan, rng);
  else if (name == "drive") plan_drive(plan, rng);
  else plan_revisit(plan, rng, changes);
  for (auto& set : plan.sets)
    for (size_t i = 0; i < set.frames.size(); ++i) {
      auto& f = set.frames[i];
      if (f.stem.empty()) f.stem = stem_of(name, i);
      f.seed = rng.next();
    }
  return plan;
}

Frame render_planned(const PresetPlan& plan, const PresetFrame& frame) {
  RenderOptions ro = frame.render ? *frame.render : plan.render;
  ro.size = plan.render.size;
  ro.hfov_deg = plan.render.hfov_deg;
  ro.gain = frame.gain;
  if (plan.video) ro.gain_jitter = 0.02;  // the drive's exposure drifts slowly instead
  return render(plan.hallway.with_ball(frame.ball), frame.pose, ro, frame.seed);
}

void write_preset(const std::string& name, const std::string& out_dir, uint64_t seed,
                  cv::Size size, const RevisitChanges& changes) {
  util::Stopwatch clock;
  const PresetPlan plan = plan_preset(name, seed, size, changes);
  util::log().info("make-hallway: preset {} planned in {:.2f} s", name, clock.seconds());
  size_t total = 0;
  for (const auto& set : plan.sets) total += set.frames.size();
  util::Progress progress("render " + name, total);
  const std::vector<int> jpeg = {cv::IMWRITE_JPEG_QUALITY, kJpegQuality,
                                 cv::IMWRITE_JPEG_OPTIMIZE, 0, cv::IMWRITE_JPEG_PROGRESSIVE, 0};
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, 6};
  for (const auto& set : plan.sets) {
    const std::string dir = set.folder.empty() ? out_dir : out_dir + "/" + set.folder;
    util::make_dirs(dir + "/masks");
    cv::VideoWriter video;
    const std::string video_path = dir + "/drive.avi";
    if (plan.video) {
      video.open(video_path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, size, true);
      if (!video.isOpened()) throw util::Error(video_path + ": OpenCV cannot open an MJPG writer");
    }
    const bool places = !plan.places.empty();
    std::ostringstream csv, poses;
    if (places) {
      csv << "file";
      poses << "file,x,y,height,heading_deg,pitch_deg,gain,ball_x,ball_y";
      for (const auto& r : plan.places) {
        csv << ',' << r.name;
        poses << ',' << r.name << "_share," << r.name << "_dist";
      }
      csv << ",margin\n";
      poses << '\n';
    } else {
      csv << "file,target,stripe_foreground,window_visible,ball_visible,stripe_visible,x,y,"
             "heading_deg,pitch_deg\n";
    }
    for (const auto& f : set.frames) {
      const Frame frame = render_planned(plan, f);
      const MaskStats stats = mask_stats(frame.mask);
      const FrameLabels l = frame_labels(stats);
      const bool target = name == "percepts" || name == "drive" ? l.stripe_foreground : f.target;
      std::vector<uchar> bytes;
      if (!cv::imencode(".jpg", frame.image, bytes, jpeg))
        throw util::Error(dir + "/" + f.stem + ".jpg: JPEG encoding failed");
      write_bytes(dir + "/" + f.stem + ".jpg", bytes);
      if (!cv::imencode(".png", frame.mask, bytes, png))
        throw util::Error(dir + "/masks/" + f.stem + ".png: PNG encoding failed");
      write_bytes(dir + "/masks/" + f.stem + ".png", bytes);
      if (plan.video) video.write(frame.image);
      if (places) {
        const PlaceLabels pl = place_labels(plan.hallway, f.pose, stats, plan.places);
        if (pl.target != f.places || pl.margin != f.margin)
          throw util::Error(dir + "/" + f.stem + ": the rendered mask disagrees with the planned "
                            "mask (internal error)");
        csv << f.stem << ".jpg";
        for (bool t : pl.target) csv << ',' << t;
        csv << ',' << pl.margin << '\n';
        poses << f.stem << ".jpg," << fmt(f.pose.x, 3) << ',' << fmt(f.pose.y, 3) << ','
              << fmt(f.pose.height, 3) << ',' << fmt(f.pose.heading_deg, 2) << ','
              << fmt(f.pose.pitch_deg, 2) << ',' << fmt(f.gain, 3) << ','
              << (f.ball.present ? fmt(f.ball.x, 3) : "") << ','
              << (f.ball.present ? fmt(f.ball.y, 3) : "");
        for (size_t p = 0; p < pl.share.size(); ++p)
          poses << ',' << fmt(pl.share[p], 5) << ',' << fmt(pl.distance[p], 3);
        poses << '\n';
        progress.step();
        continue;
      }
      csv << f.stem << ".jpg," << target << ',' << l.stripe_foreground << ',' << l.window_visible
          << ',' << l.ball_visible << ',' << l.stripe_visible << ',' << fmt(f.pose.x, 3) << ','
          << fmt(f.pose.y, 3) << ',' << fmt(f.pose.heading_deg, 2) << ','
          << fmt(f.pose.pitch_deg, 2) << '\n';
      progress.step();
    }
    write_text(dir + "/labels.csv", csv.str());
    if (places) write_text(dir + "/poses.csv", poses.str());
    if (plan.video) {
      video.release();
      cv::VideoCapture check(video_path);
      cv::Mat img;
      size_t frames = 0;
      while (check.isOpened() && check.read(img)) ++frames;
      if (frames != set.frames.size())
        throw util::Error(video_path + ": OpenCV reads back " + std::to_string(frames) +
                          " frames, wrote " + std::to_string(set.frames.size()));
    }
  }
  progress.done();
  util::log().info("make-hallway: preset {}: {} frames of {}x{} in {} in {:.2f} s", name, total,
                   size.width, size.height, out_dir, clock.seconds());
}

}  // namespace wmscene::sim
