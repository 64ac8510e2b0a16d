// bench-paper: the paper's experiments on the simulated hallway and on the real frames, run
// through the library (build_model, Perceiver, the voting task, the baselines). Each
// subcommand writes one Markdown fragment and PNG plots; bench/reproduce-paper and
// bench/real-hallway assemble the reports in docs/results/.
//
//   bench-paper exp1   --train DIR --test DIR --work DIR --md FILE --images DIR   (Experiment 1)
//   bench-paper voting --train DIR --exp2 DIR --exp3 DIR --exp4 DIR ...          (Exp 2-5, 4.3)
//   bench-paper real   --data DIR --work DIR --md FILE                           (real frames)
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "features/cli_options.hpp"
#include "baselines/baselines.hpp"
#include "eval/masks.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "model/model.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/perceiver.hpp"
#include "pipeline/runtime.hpp"
#include "util/plot.hpp"
#include "scene/blobs.hpp"
#include "sim/classes.hpp"
#include "sim/hallway.hpp"
#include "sim/presets.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/rng.hpp"
#include "util/timer.hpp"
#include "wm/voting.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

// ------------------------------------------------------------------------------------------
// Small helpers

// printf of one number; "-" for NaN (a figure not measured).
std::string fmt(const char* f, double v) {
  if (std::isnan(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

void write_text(const std::string& path, const std::string& text) {
  util::AtomicFile f(path);
  std::ofstream out(f.temp_path());
  out << text;
  out.close();
  if (!out) throw util::Error(path + ": write failed");
  f.commit();
}

// Mask of a frame written by make-hallway: DIR/masks/<stem>.png next to DIR/<stem>.jpg.
cv::Mat load_mask(const std::string& image_path) { return eval::read_mask(eval::mask_path(image_path)); }

// The paper's symbol of a ground-truth class (Table 1), or "".
std::string paper_symbol(int cls) {
  switch (cls) {
    case 1: return "Object1";
    case 2: return "Object3";
    case 3: return "Object6";
    case 4: return "Object9";
    case 5: return "Object10";
    case 6: return "Object12";
    default: return "";
  }
}

// Names the percepts of a model trained on make-hallway frames by the majority ground-truth
// class of their training windows: "BlackStripe", "WoodPanel#2" (a second percept of the same
// class), with the purity (share of its windows in that class).
struct PerceptNames {
  std::map<std::string, std::string> by_model_name;  // percept_03 -> BlackStripe
  std::vector<std::string> rows;                     // table rows for the report
  std::vector<double> purity;                        // per percept: the share of its named class
  std::vector<int> cls;                              // per percept: the class it is named after
};

// The names from per-percept class counts of their training units.
PerceptNames names_from_counts(const model::Model& m, const std::vector<std::array<int64_t, sim::kNumClasses>>& counts) {
  PerceptNames out;
  std::map<std::string, int> used;
  for (size_t p = 0; p < m.percepts.size(); ++p) {
    const auto& c = counts[p];
    const int best = int(std::max_element(c.begin(), c.end()) - c.begin());
    const int64_t total = std::accumulate(c.begin(), c.end(), int64_t(0));
    std::string name = sim::class_name(sim::ClassId(best));
    const int k = ++used[name];
    if (k > 1) name += "#" + std::to_string(k);
    out.by_model_name[m.percepts[p].name] = name;
    const double purity = total ? double(c[size_t(best)]) / double(total) : 0.0;
    out.purity.push_back(purity);
    out.cls.push_back(best);
    std::string sym = paper_symbol(best);
    out.rows.push_back("| " + m.percepts[p].name + " | " + name + " | " + (sym.empty() ? "-" : sym) + " | " +
                       std::to_string(m.percepts[p].size) + " | " + fmt("%.0f%%", 100 * purity) + " |");
  }
  return out;
}

PerceptNames name_percepts(const model::Model& m, pipeline::Perceiver& perceiver) {
  const size_t P = m.percepts.size();
  std::vector<std::array<int64_t, sim::kNumClasses>> counts(P);
  for (auto& c : counts) c.fill(0);
  if (m.params.keypoint_units()) {
    // Keypoint models: each training frame perceived again (its keypoints find their own rows),
    // a keypoint's class the majority class of the 15 x 15 pixels around it (as evaluate --masks).
    for (const auto& file : m.provenance.files) {
      const cv::Mat mask = load_mask(file);
      const pipeline::Perception p = perceiver.perceive(io::load_image(file), file);
      const auto truth = eval::point_truth(mask, p.points);
      for (size_t u = 0; u < truth.size(); ++u) {
        const int32_t l = p.labels.labels[u];
        if (l > 0) ++counts[size_t(l - 1)][size_t(std::min(truth[u].cls, sim::kNumClasses - 1))];
      }
    }
    return names_from_counts(m, counts);
  }
  size_t row = 0;
  const size_t n = m.labels.size();
  for (size_t f = 0; f < m.provenance.files.size() && row < n; ++f) {
    const cv::Mat mask = load_mask(m.provenance.files[f]);
    const auto g = features::WindowGrid::of(mask.cols, mask.rows, m.params);
    const auto cls = eval::window_classes(mask, g, eval::mask_path(m.provenance.files[f]));
    for (int w = 0; w < g.count() && row < n; ++w, ++row) {
      if (m.frame_of[row] != int32_t(f)) throw util::Error("model: database rows are not in frame order");
      const int l = m.labels[row];
      if (l > 0) ++counts[size_t(l - 1)][size_t(cls[size_t(w)])];
    }
  }
  return names_from_counts(m, counts);
}

// "percept_03_NL" -> "BlackStripe_NL" with the names; other strings unchanged.
std::string rename_chunk(const std::string& s, const PerceptNames& names) {
  const size_t u = s.rfind('_');
  if (u == std::string::npos) return s;
  auto it = names.by_model_name.find(s.substr(0, u));
  return it == names.by_model_name.end() ? s : it->second + s.substr(u);
}

model::Model build(const std::string& images, const std::string& out, const features::FeatureParams& params,
                   const std::string& device, pipeline::BuildReport* rep) {
  pipeline::BuildOptions bo;
  bo.images = images;
  bo.out = out;
  bo.device = device;
  bo.params = params;
  return pipeline::build_model(bo, rep);
}

// The paper's chunk sets: every blob a chunk (pipeline's default offers the 3 of largest area x
// idf, docs/percepts.md), so the experiments here stay the paper's protocol.
pipeline::PerceiveOptions paper_perceive(const std::string& device) {
  pipeline::PerceiveOptions po;
  po.device = device;
  po.max_chunks = 0;
  return po;
}

double stage_seconds(const pipeline::BuildReport& r, const std::string& name) {
  for (const auto& s : r.stages)
    if (s.name == name) return s.seconds;
  return 0;
}

// Right half of segmentation_image (the segmentation alone).
cv::Mat segmentation_only(const model::Model& m, const cv::Mat& bgr, const pipeline::Perception& p) {
  const cv::Mat both = pipeline::segmentation_image(m, bgr, p.grid, p.labels.labels);
  return both(cv::Rect(bgr.cols, 0, bgr.cols, bgr.rows)).clone();
}

cv::Mat captioned(const cv::Mat& img, const std::string& caption, cv::Size size) {
  cv::Mat r;
  cv::resize(img, r, size, 0, 0, cv::INTER_AREA);
  cv::Mat out(size.height + 18, size.width, CV_8UC3, cv::Scalar(255, 255, 255));
  r.copyTo(out(cv::Rect(0, 18, size.width, size.height)));
  cv::putText(out, caption, {4, 13}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return out;
}

// ------------------------------------------------------------------------------------------
// Experiment 1

struct Exp1Args {
  std::string train, test, work, md, images, device = "auto";
  std::string windows = "15:10,18:12,21:14,24:16";
  std::string gabor = "0,1,2,3";
};

int run_exp1(const Exp1Args& a) {
  util::make_dirs(a.work);
  util::make_dirs(a.images);
  std::vector<std::pair<int, int>> windows;
  {
    std::stringstream ss(a.windows);
    std::string tok;
    while (std::getline(ss, tok, ',')) {
      int n = 0, m = 0;
      if (std::sscanf(tok.c_str(), "%d:%d", &n, &m) != 2) throw util::InputError("--windows: '" + tok + "' is not N:M");
      windows.push_back({n, m});
    }
  }
  std::vector<int> gabors;
  {
    std::stringstream ss(a.gabor);
    std::string tok;
    while (std::getline(ss, tok, ',')) gabors.push_back(std::stoi(tok));
  }
  const auto test_files = pipeline::resolve_images(a.test);
  std::vector<cv::Mat> test_images, test_masks;
  for (const auto& f : test_files) {
    test_images.push_back(io::load_image(f));
    test_masks.push_back(load_mask(f));
  }
  // Fig. 9 frame: the test frame showing the most classes 1-6.
  size_t fig_frame = 0;
  int fig_best = -1;
  for (size_t i = 0; i < test_masks.size(); ++i) {
    const auto st = sim::mask_stats(test_masks[i]);
    int k = 0;
    for (int c = 1; c <= 6; ++c) k += st.pixels[size_t(c)] > 0;
    if (k > fig_best) fig_best = k, fig_frame = i;
  }

  std::ostringstream md;
  md << "## Experiment 1: percepts and segmentation\n\n"
     << "Percepts learned from the 20 `percepts/train` frames (default cut: the condensed tree, "
        "docs/percepts.md), then the 9 `percepts/test` frames segmented through the model's search "
        "tree. A window's class is the majority class of its pixels in the ground-truth mask; for "
        "each class, the error is the share of its windows whose label is not the class's majority "
        "percept; each cell gives it over all the class's windows (an unassigned window counts as an error) / over its assigned windows only. `merged` lists classes whose majority "
        "percept is the same percept (they are not told apart). Time per frame: median over the 9 "
        "test frames of features + labels + blobs (device: see below). Gabor set 0 = colour only.\n\n"
     << "| N | M | Gabor | percepts | unassigned (test) | BlackStripe | LightWindow | WoodPanel | WhiteFloor | "
        "YellowFloor | GreenBall | mean 1-6 | merged | build s (features / MST) | ms per frame (features / labels) |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::map<std::pair<int, int>, cv::Mat> fig9;  // (window index, gabor) -> segmentation of fig_frame
  std::string device_name;
  for (size_t wi = 0; wi < windows.size(); ++wi) {
    for (int gs : gabors) {
      features::FeatureParams params;
      params.window = windows[wi].first;
      params.shift = windows[wi].second;
      params.gabor_set = gs;
      params.Check();
      const std::string out = a.work + "/exp1_N" + std::to_string(params.window) + "_g" + std::to_string(gs) + ".h5";
      util::log().info("exp1: building {}", params.describe());
      pipeline::BuildReport rep;
      const model::Model m = build(a.train, out, params, a.device, &rep);
      pipeline::Perceiver perceiver(m, paper_perceive(a.device));
      device_name = perceiver.extractor().device_name();
      // counts[class][label]
      std::vector<std::map<int, int64_t>> counts(sim::kNumClasses);
      std::vector<double> feat_ms, lab_ms, total_ms;
      int64_t unassigned = 0, windows_total = 0;
      for (size_t i = 0; i < test_images.size(); ++i) {
        const auto p = perceiver.perceive(test_images[i], test_files[i]);
        feat_ms.push_back(p.features_ms);
        lab_ms.push_back(p.labels_ms);
        total_ms.push_back(p.features_ms + p.labels_ms + p.blobs_ms);
        const auto cls = eval::window_classes(test_masks[i], p.grid, eval::mask_path(test_files[i]));
        for (size_t w = 0; w < cls.size(); ++w) {
          ++counts[size_t(cls[w])][p.labels.labels[w]];
          unassigned += p.labels.labels[w] == 0;
          ++windows_total;
        }
        if (i == fig_frame && params.window == 15 && (gs == 0 || gs == 1))
          fig9[{int(wi), gs}] = segmentation_only(m, test_images[i], p);
      }
      md << "| " << params.window << " | " << params.shift << " | " << (gs == 0 ? "colour only" : std::string(gs == 1 ? "I" : gs == 2 ? "II" : "III"))
         << " | " << m.percepts.size() << " | " << fmt("%.1f%%", 100.0 * double(unassigned) / double(windows_total));
      std::map<int, std::vector<int>> owner;  // majority percept -> classes
      double sum = 0;
      int nsum = 0;
      for (int c = 1; c <= 6; ++c) {
        int64_t tot = 0, best = 0;
        int best_label = 0;
        for (auto& [l, k] : counts[size_t(c)]) {
          tot += k;
          if (l != 0 && k > best) best = k, best_label = l;
        }
        if (tot == 0) {
          md << " | -";
          continue;
        }
        const double err = 1.0 - double(best) / double(tot);
        const int64_t assigned = tot - (counts[size_t(c)].count(0) ? counts[size_t(c)].at(0) : 0);
        sum += err, ++nsum;
        if (best_label) owner[best_label].push_back(c);
        md << " | " << fmt("%.0f%%", 100 * err) << " / "
           << (assigned ? fmt("%.0f%%", 100.0 * (1.0 - double(best) / double(assigned))) : std::string("-"));
      }
      std::string merged;
      for (auto& [l, cs] : owner)
        if (cs.size() > 1) {
          if (!merged.empty()) merged += "; ";
          for (size_t k = 0; k < cs.size(); ++k) merged += (k ? "+" : "") + sim::class_name(sim::ClassId(cs[k]));
        }
      md << " | " << fmt("%.0f%%", nsum ? 100 * sum / nsum : 0.0) << " | " << (merged.empty() ? "-" : merged) << " | "
         << fmt("%.1f", stage_seconds(rep, "features")) << " / " << fmt("%.1f", stage_seconds(rep, "mst")) << " | "
         << fmt("%.0f", util::median(feat_ms)) << " / " << fmt("%.0f", util::median(lab_ms)) << " |\n";
      std::error_code ec;
      fs::remove(out, ec);  // the models are large and not needed afterwards
    }
  }
  md << "\nFeature device: " << device_name << ".\n\n";
  // Fig. 9.
  if (fig9.count({0, 0}) && fig9.count({0, 1})) {
    const cv::Size sz(300, 200);
    std::vector<cv::Mat> panels = {captioned(test_images[fig_frame], "frame", sz),
                                   captioned(sim::colorize_mask(test_masks[fig_frame]), "ground truth", sz),
                                   captioned(fig9[{0, 0}], "colour only (N=15, M=10)", sz),
                                   captioned(fig9[{0, 1}], "colour + texture (set I)", sz)};
    plot::write_png(a.images + "/exp1-fig9.png", plot::tile(panels, 4));
    md << "Fig. 9 comparison on `" << fs::path(test_files[fig_frame]).filename().string()
       << "` (percept colours = the mean colour of each percept's training windows; grey = unassigned):\n\n"
       << "![Fig. 9](images/exp1-fig9.png)\n\n";
  }
  write_text(a.md, md.str());
  return 0;
}

// ------------------------------------------------------------------------------------------
// Experiments 2-5 and the run-time analysis

struct Perceived {
  std::vector<wm::VotingImage> images;
  std::vector<bool> ball;  // ball_visible per image (from the mask)
  std::vector<double> feat_ms, hist_ms, gabor_ms, lab_ms, blob_ms;
};

Perceived perceive_frames(pipeline::Perceiver& perceiver, const std::vector<cv::Mat>& frames,
                          const std::vector<bool>& targets, const std::vector<bool>& balls) {
  Perceived out;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto p = perceiver.perceive(frames[i], "frame " + std::to_string(i));
    out.images.push_back({perceiver.chunk_percepts(p), bool(targets[i]), {}});  // presence only
    out.ball.push_back(balls[i]);
    out.feat_ms.push_back(p.features_ms);
    out.hist_ms.push_back(perceiver.extractor().last_times().hist_ms);
    out.gabor_ms.push_back(perceiver.extractor().last_times().gabor_ms + perceiver.extractor().last_times().texture_ms);
    out.lab_ms.push_back(p.labels_ms);
    out.blob_ms.push_back(p.blobs_ms);
  }
  return out;
}

Perceived perceive_dir(pipeline::Perceiver& perceiver, const std::string& dir) {
  const io::LabelTable t = io::read_labels(dir + "/labels.csv");
  const auto target = t.binary_column("target");
  const auto ball = t.binary_column("ball_visible");
  std::vector<cv::Mat> frames;
  std::vector<bool> ts, bs;
  for (size_t i = 0; i < t.paths.size(); ++i) {
    frames.push_back(io::load_image(t.paths[i]));
    ts.push_back(target[i] == 1);
    bs.push_back(ball[i] == 1);
  }
  return perceive_frames(perceiver, frames, ts, bs);
}

// Chunks from the ground truth instead of the percepts: each window gets the majority class of
// its pixels, blobs of equal class on the window grid (the same blob rule), one chunk per blob
// named by its class (classes 1-9; Unknown gives none). Isolates the voting task from the vision.
std::vector<wm::VotingImage> ground_truth_chunks(const std::vector<cv::Mat>& masks, const std::vector<bool>& targets,
                                                const scene::BlobOptions& blobs) {
  std::vector<wm::VotingImage> out;
  const features::FeatureParams params;
  for (size_t i = 0; i < masks.size(); ++i) {
    const cv::Mat& mask = masks[i];
    const auto g = features::WindowGrid::of(mask.cols, mask.rows, params);
    scene::LabelGrid lg;
    lg.cols = g.cols, lg.rows = g.rows;
    for (int c : eval::window_classes(mask, g, "mask " + std::to_string(i + 1))) lg.labels.push_back(c);
    wm::VotingImage img;
    img.target = targets[i];
    for (const auto& ch : scene::find_chunks(lg, blobs)) img.percepts.push_back(sim::class_name(sim::ClassId(ch.percept)));
    out.push_back(std::move(img));
  }
  return out;
}

std::vector<wm::VotingImage> ground_truth_images(const std::string& dir, const scene::BlobOptions& blobs) {
  const io::LabelTable t = io::read_labels(dir + "/labels.csv");
  const auto target = t.binary_column("target");
  std::vector<cv::Mat> masks;
  std::vector<bool> ts;
  for (size_t i = 0; i < t.paths.size(); ++i) {
    masks.push_back(load_mask(t.paths[i]));
    ts.push_back(target[i] == 1);
  }
  return ground_truth_chunks(masks, ts, blobs);
}

std::vector<std::string> ground_truth_vocab() {
  std::vector<std::string> v;
  // The classes of the paper's presets (the revisit preset's door and notice board never appear
  // there, and a larger vocabulary would change the WM's code size).
  for (int c = 1; c < static_cast<int>(sim::ClassId::Door); ++c) v.push_back(sim::class_name(sim::ClassId(c)));
  return v;
}

// exp3's plan with the ball moved so that share_t of the targets and share_n of the
// non-targets show it; frames rendered in memory.
std::vector<cv::Mat> render_exp3_variant(uint64_t seed, double share_t, double share_n,
                                         std::vector<bool>* targets, std::vector<bool>* balls,
                                         std::vector<cv::Mat>* masks) {
  sim::PresetPlan plan = sim::plan_preset("exp3", seed);
  auto& frames = plan.sets.at(0).frames;
  std::vector<size_t> t_idx, n_idx;
  for (size_t i = 0; i < frames.size(); ++i) (frames[i].target ? t_idx : n_idx).push_back(i);
  util::Rng rng(seed * 7919 + 17);
  auto want = [&](const std::vector<size_t>& idx, double share) {
    std::vector<bool> w(frames.size(), false);
    // Keep the preset's ball frames first, then add (or drop) in index order.
    const size_t k = size_t(std::lround(share * double(idx.size())));
    std::vector<size_t> order;
    for (size_t i : idx)
      if (frames[i].ball.present) order.push_back(i);
    for (size_t i : idx)
      if (!frames[i].ball.present) order.push_back(i);
    for (size_t j = 0; j < k && j < order.size(); ++j) w[order[j]] = true;
    return w;
  };
  const auto wt = want(t_idx, share_t), wn = want(n_idx, share_n);
  std::vector<cv::Mat> out;
  for (size_t i = 0; i < frames.size(); ++i) {
    auto& f = frames[i];
    const bool ball = frames[i].target ? wt[i] : wn[i];
    if (!ball) f.ball.present = false;
    if (ball && !f.ball.present) {  // place one on the floor in front of the camera, in view
      bool ok = false;
      for (int tries = 0; tries < 400 && !ok; ++tries) {
        sim::Ball b;
        b.present = true;
        const double dist = rng.uniform(1.7, 4.5);
        const double ang = (f.pose.heading_deg + rng.uniform(-15, 15)) * M_PI / 180;
        const double lim = plan.hallway.options().width / 2 - b.radius - 0.03;
        b.x = std::clamp(f.pose.x + dist * std::cos(ang), b.radius + 0.05, plan.hallway.options().length - b.radius - 0.05);
        b.y = std::clamp(f.pose.y + dist * std::sin(ang), -lim, lim);
        if (std::hypot(f.pose.x - b.x, f.pose.y - b.y) < b.radius + 0.35) continue;
        const auto st = sim::mask_stats(sim::render_mask(plan.hallway.with_ball(b), f.pose, plan.render));
        const bool shown = st.pixels[size_t(sim::ClassId::GreenBall)] >= 0.002 * double(st.total);
        const bool label_kept = f.target ? double(st.stripe_lower) >= 0.02 * double(st.total)
                                         : st.pixels[size_t(sim::ClassId::BlackStripe)] == 0;
        if (shown && label_kept) f.ball = b, ok = true;
      }
      if (!ok) throw util::Error("exp3 variant: found no ball position for frame " + f.stem);
    }
    sim::Frame fr = sim::render_planned(plan, f);
    out.push_back(fr.image);
    masks->push_back(fr.mask);
    targets->push_back(f.target);
    balls->push_back(f.ball.present);
  }
  return out;
}

struct RunStats {
  std::vector<int> totals;  // per seed
  wm::VotingResult first;   // seed 1
  std::vector<double> conj_weights;  // seed 1: every conjunctive weight in unit order
  double mean() const { return std::accumulate(totals.begin(), totals.end(), 0.0) / double(totals.size()); }
  std::string cell() const {
    if (totals.empty()) return "-";  // not run (capacity_fits)
    const auto [lo, hi] = std::minmax_element(totals.begin(), totals.end());
    if (totals.size() == 1) return std::to_string(totals[0]);
    return fmt("%.0f", mean()) + " (" + std::to_string(*lo) + "-" + std::to_string(*hi) + ")";
  }
};

wm::VotingOptions voting_options(const std::vector<std::string>& vocab, int W, double eps, double alpha,
                                 uint64_t seed) {
  wm::VotingOptions vo;
  vo.wm.capacity = W;
  vo.wm.epsilon = eps;
  vo.wm.alpha = alpha;
  vo.wm.init_mean = 0.25;
  vo.wm.seed = seed;
  vo.seed = seed;
  vo.percepts = vocab;
  return vo;
}

// The most conjunctive units a run of the voting experiment here may hold: (2 x percepts + 1)^W
// weights. A keypoint model's vocabulary (hundreds of percepts) passes it at W = 2, not at W = 3
// (about 2e9 units, 14 GiB of weights).
constexpr uint64_t kMaxBenchConjUnits = uint64_t(1) << 25;

bool capacity_fits(size_t percepts, int W) {
  wm::Options o;
  o.capacity = W;
  o.chunk_size = int(2 * percepts);
  const uint64_t units = o.conj_units();
  return units > 0 && units <= kMaxBenchConjUnits;
}

// The voting experiment over seeds; for seed 1 also the learned weights (the same trials
// replayed through a Voter, checked against run_voting_experiment's totals). Empty (a "-" cell)
// where the capacity's conjunctive code does not fit (capacity_fits).
RunStats run_wm(const std::vector<wm::VotingImage>& images, const std::vector<std::string>& vocab, int W,
                double eps, double alpha, int seeds) {
  RunStats s;
  if (!capacity_fits(vocab.size(), W)) {
    static std::set<std::pair<size_t, int>> told;  // one warning per vocabulary size and capacity
    if (told.insert({vocab.size(), W}).second)
      util::log().warn("voting: W = {} over {} percepts is more than {} conjunctive units; not run", W, vocab.size(),
                     kMaxBenchConjUnits);
    return s;
  }
  for (int sd = 1; sd <= seeds; ++sd) {
    const auto vo = voting_options(vocab, W, eps, alpha, uint64_t(sd));
    auto r = wm::run_voting_experiment(images, vo);
    s.totals.push_back(r.test_total);
    if (sd == 1) {
      const auto sched = wm::voting_schedule(images, vo);
      wm::Voter v(vocab, vo.wm);
      int train = 0, test = 0;
      for (size_t i : sched.train) {
        train += v.vote(images[i].percepts).target == images[i].target;
        v.feedback(images[i].target);
      }
      for (size_t i : sched.test) {
        test += v.vote(images[i].percepts).target == images[i].target;
        v.feedback(images[i].target);
      }
      v.flush();
      if (train != r.train_total || test != r.test_total)
        throw util::Error("voting replay differs from run_voting_experiment (W=" + std::to_string(W) + ")");
      const auto& w = v.wm();
      for (uint64_t u = 0; u < w.options().conj_units(); ++u) s.conj_weights.push_back(w.weight(w.conj_offset() + u));
      s.first = std::move(r);
    }
  }
  return s;
}

// SVM learning curve (Fig. 18): trial t is predicted by an SVM trained on trials 0..t-1
// (chance, 0.5, until both classes have been seen).
std::vector<uint8_t> svm_online_correct(const std::vector<wm::VotingImage>& images, const wm::VotingOptions& vo) {
  const auto sched = wm::voting_schedule(images, vo);
  std::vector<std::vector<double>> xs;
  std::vector<bool> ys;
  std::vector<uint8_t> out;
  for (size_t t = 0; t < sched.train.size(); ++t) {
    const auto& img = images[sched.train[t]];
    const auto x = baselines::presence_vector(img.percepts, vo.percepts);
    bool pred = false;
    if (std::count(ys.begin(), ys.end(), true) > 0 && std::count(ys.begin(), ys.end(), false) > 0) {
      baselines::LinearSvm svm(vo.percepts);
      svm.train(xs, ys);
      pred = svm.predict(x);
    }
    out.push_back(pred == img.target);
    xs.push_back(x);
    ys.push_back(img.target);
  }
  return out;
}

std::vector<double> perceptron_weights(const std::vector<wm::VotingImage>& images, const wm::VotingOptions& vo) {
  const auto sched = wm::voting_schedule(images, vo);
  baselines::Perceptron p(vo.percepts);
  for (size_t i : sched.train) p.train(baselines::presence_vector(images[i].percepts, vo.percepts), images[i].target);
  return p.weights();
}

struct ToolkitRef {  // WM-SPEC.md, init 0.25 alpha 0.1: eps 0 / eps 0.05 per exp (2, 3, 4), W = 1..3
  const char* cells[3][3] = {{"4993 / 4799", "4966 / 4802", "2855 / 3106"},
                             {"4424 / 4498", "4104 / 4344", "3274 / 4008"},
                             {"4870 / 4685", "4551 / 4515", "4280 / 4431"}};
  const int paper[3][6] = {{2461, 2452, 2512, 2407, 2477, 2480},
                           {5000, 4808, 5000, 4613, 5000, 4860},
                           {5000, 4831, 5000, 4699, 5000, 4836}};
};

std::string code_text(const wm::CodeWeight& c, const PerceptNames& names) {
  std::string s;
  for (size_t k = 0; k < c.names.size(); ++k) s += (k ? ", " : "") + rename_chunk(c.names[k], names);
  return s;
}

// A 400 x 250 plot panel with its title and axis labels.
plot::PlotOptions panel(const std::string& title, const std::string& xlabel, const std::string& ylabel) {
  plot::PlotOptions o;
  o.width = 400, o.height = 250;
  o.title = title;
  o.xlabel = xlabel;
  o.ylabel = ylabel;
  return o;
}


struct VotingArgs {
  std::string train, exp2, exp3, exp4, md, images, work, device = "auto", model;
  std::string title = "Experiments 2-5: the voting task", image_prefix = "voting-";
  int seeds = 5;
  uint64_t exp3_seed = 1;
  bool variants = true, ground_truth_control = true;
  double alpha = 0.1;
};

// The exploration rates of Table 6.
constexpr double kEps[2] = {0.0, 0.05};

// One perceived image set of the voting task (exp2, exp3, exp4).
struct VotingSet {
  std::string name;
  Perceived data;
};

// The runs behind Tables 6-10 and the figures, per set: the WM for W = 1..3 and each kEps
// ([set][(W-1)*2 + eps index]) and the baselines (perceptron frozen and learning, SVM).
struct VotingRuns {
  std::vector<std::vector<RunStats>> wm;
  std::vector<baselines::BaselineResult> pct, svm, pct_learn;
};

// The heading and the percept table.
void write_percepts(std::ostringstream& md, const VotingArgs& a, const model::Model& m,
                    const pipeline::BuildReport& rep, double build_s, const PerceptNames& names) {
  const bool kp = m.params.keypoint_units();
  md << "## " << a.title << "\n\n"
     << "One model learned from `percepts/train` (" << m.params.describe() << ", " << m.percepts.size()
     << " percepts; " << (rep.stages.empty() ? "loaded" : "built") << " in " << fmt("%.1f", build_s)
     << " s); every frame of `exp2`, `exp3` and `exp4` perceived through it ("
     << (kp ? "one chunk per percept present" : "4-connected blobs, every blob a chunk")
     << "). Percepts are named by the majority ground-truth class of their training "
     << (kp ? "keypoints (each read over the 15 x 15 pixels around it; " : "windows (")
     << "the paper's symbols beside)";
  if (names.rows.size() <= 40) {
    md << ":\n\n| percept | named | paper | training " << (kp ? "keypoints" : "windows")
       << " | purity |\n|---|---|---|---|---|\n";
    for (auto& r : names.rows) md << r << "\n";
    return;
  }
  // Many small percepts (keypoints): one row per class they are named after.
  struct ClassRow {
    int percepts = 0, pure = 0;
    int64_t units = 0;
  };
  std::map<int, ClassRow> by_class;
  for (size_t p = 0; p < names.cls.size(); ++p) {
    ClassRow& r = by_class[names.cls[p]];
    ++r.percepts;
    r.pure += names.purity[p] >= 0.8;
    r.units += m.percepts[p].size;
  }
  md << "; " << names.rows.size() << " percepts, summed per class:\n\n"
     << "| named after | paper | percepts | of them >= 80% pure | training rows |\n|---|---|---|---|---|\n";
  for (const auto& [c, r] : by_class) {
    const std::string sym = paper_symbol(c);
    md << "| " << sim::class_name(sim::ClassId(c)) << " | " << (sym.empty() ? "-" : sym) << " | " << r.percepts << " | "
       << r.pure << " | " << r.units << " |\n";
  }
}

// Chunks per image.
void write_chunks_per_image(std::ostringstream& md, const std::vector<VotingSet>& exps, const PerceptNames& names) {
  md << "\n### Chunks per image\n\n| set | images | chunks per image: median (min-max) | distinct percepts per image: median |"
        " percepts present in >= 90% of targets | ... of non-targets |\n|---|---|---|---|---|---|\n";
  for (auto& e : exps) {
    std::vector<double> nc, nd;
    std::map<std::string, int> in_t, in_n;
    int nt = 0, nn = 0;
    for (auto& img : e.data.images) {
      nc.push_back(double(img.percepts.size()));
      std::set<std::string> d(img.percepts.begin(), img.percepts.end());
      nd.push_back(double(d.size()));
      (img.target ? nt : nn)++;
      for (auto& p : d) ++(img.target ? in_t : in_n)[names.by_model_name.at(p)];
    }
    auto common = [](std::map<std::string, int>& m, int n) {
      std::string s;
      for (auto& [k, v] : m)
        if (v >= 0.9 * n) s += (s.empty() ? "" : ", ") + k + fmt(" (%.0f%%)", 100.0 * v / n);
      return s.empty() ? std::string("-") : s;
    };
    md << "| " << e.name << " | " << e.data.images.size() << " | " << fmt("%.0f", util::median(nc)) << " ("
       << fmt("%.0f", *std::min_element(nc.begin(), nc.end())) << "-" << fmt("%.0f", *std::max_element(nc.begin(), nc.end()))
       << ") | " << fmt("%.0f", util::median(nd)) << " | " << common(in_t, nt) << " | " << common(in_n, nn) << " |\n";
  }
}

// Table 6's WM runs and the baselines of Table 10.
VotingRuns run_tables(const std::vector<VotingSet>& exps, const std::vector<std::string>& vocab, const VotingArgs& a) {
  std::vector<std::vector<RunStats>> runs(exps.size());  // [exp][ (W-1)*2 + e ]
  std::vector<baselines::BaselineResult> pct(exps.size()), svm(exps.size()), pct_learn(exps.size());
  for (size_t e = 0; e < exps.size(); ++e) {
    for (int W = 1; W <= 3; ++W)
      for (int k = 0; k < 2; ++k) {
        util::log().info("{}: W={} eps={}", exps[e].name, W, kEps[k]);
        runs[e].push_back(run_wm(exps[e].data.images, vocab, W, kEps[k], a.alpha, a.seeds));
      }
    auto vo = voting_options(vocab, 1, 0, a.alpha, 1);
    vo.learn_during_test = false;
    pct[e] = baselines::run_perceptron_experiment(exps[e].data.images, vo);
    svm[e] = baselines::run_svm_experiment(exps[e].data.images, vo);
    vo.learn_during_test = true;
    pct_learn[e] = baselines::run_perceptron_experiment(exps[e].data.images, vo);
  }
  return {std::move(runs), std::move(pct), std::move(svm), std::move(pct_learn)};
}

// Table 6: the WM against the toolkit and the paper.
void write_table6(std::ostringstream& md, const VotingArgs& a, const VotingRuns& r) {
  const auto& runs = r.wm;
  ToolkitRef ref;
  md << "\n### Table 6: correct of 5000 test trials\n\n"
     << "80 training trials alternating target / non-target, then 5000 test trials on images drawn "
        "at random, learning on throughout (the paper's protocol); initial weights 0.25 +- 0.001, "
        "alpha " << a.alpha << ", gamma 0.99, lambda 0, NO_OR, state size 1. Ours: mean (min-max) over seeds 1-"
     << a.seeds << " (the seed sets the initial weights, the exploration and the test draws). "
        "Toolkit: WMtk 1.0.5 on synthetic chunk sets (WM-SPEC.md, init 0.25, alpha 0.1, mean of 5 seeds).\n\n"
     << "| W | eps | Exp 2 ours | Exp 2 toolkit | Exp 2 paper | Exp 3 ours | Exp 3 toolkit | Exp 3 paper | Exp 4 ours | Exp 4 toolkit | Exp 4 paper |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (int W = 1; W <= 3; ++W)
    for (int k = 0; k < 2; ++k) {
      md << "| " << W << " | " << fmt("%.2f", kEps[k]);
      for (size_t e = 0; e < 3; ++e) {
        std::string tk = ref.cells[W - 1][e];
        tk = k == 0 ? tk.substr(0, tk.find(" /")) : tk.substr(tk.find("/ ") + 2);
        md << " | " << runs[e][size_t((W - 1) * 2 + k)].cell() << " | " << tk << " | " << ref.paper[W - 1][e * 2 + size_t(k)];
      }
      md << " |\n";
    }
}

// Table 10: the baselines (Experiment 5).
void write_table10(std::ostringstream& md, const VotingRuns& r) {
  const auto &pct = r.pct, &svm = r.svm, &pct_learn = r.pct_learn;
  md << "\n### Table 10: the baselines (Experiment 5), correct of 5000\n\n"
     << "Same training trials and test draws (seed 1). Perceptron: eqs. 7-9, alpha 0.1, weights 0 at "
        "the start; frozen after training (WM-SPEC.md's comparison) and, beside it, learning on "
        "during the test. SVM: linear kernel, C = 1, trained once on the 80 training trials.\n\n"
     << "| | Exp 2 PCT | Exp 2 SVM | Exp 3 PCT | Exp 3 SVM | Exp 4 PCT | Exp 4 SVM |\n|---|---|---|---|---|---|---|\n"
     << "| ours (frozen perceptron) | " << pct[0].test_total << " | " << svm[0].test_total << " | " << pct[1].test_total
     << " | " << svm[1].test_total << " | " << pct[2].test_total << " | " << svm[2].test_total << " |\n"
     << "| ours (perceptron learning in test) | " << pct_learn[0].test_total << " | - | " << pct_learn[1].test_total
     << " | - | " << pct_learn[2].test_total << " | - |\n"
     << "| toolkit study (WM-SPEC.md) | 5000 | 5000 | 4990 | 5000 | 4796 | 5000 |\n"
     << "| paper | 4907 | 5000 | 4919 | 5000 | 4943 | 5000 |\n";
}

// Tables 7-9: the largest learned conjunctive weights per set.
void write_tables7to9(std::ostringstream& md, const std::vector<VotingSet>& exps, const VotingRuns& r,
                      const PerceptNames& names) {
  const auto& runs = r.wm;
  for (size_t e = 0; e < exps.size(); ++e) {
    md << "\n### Table " << 7 + e << ": largest learned conjunctive weights, " << exps[e].name << " (seed 1)\n\n"
       << "Slots in order (slot 0 first); `_L` votes target, `_NL` non-target; the three largest "
          "weights that learning changed, with their values.\n\n"
       << "| W | eps | peak 1 | peak 2 | peak 3 |\n|---|---|---|---|---|\n";
    for (int W = 1; W <= 3; ++W)
      for (int k = 0; k < 2; ++k) {
        const auto& codes = runs[e][size_t((W - 1) * 2 + k)].first.top_codes;
        md << "| " << W << " | " << fmt("%.2f", kEps[k]);
        for (size_t c = 0; c < 3; ++c)
          md << " | " << (c < codes.size() ? code_text(codes[c], names) + fmt(" (%.3f)", codes[c].weight) : std::string("-"));
        md << " |\n";
      }
  }
}

// Figures 12-18: per experiment, WM weights (W=1..3, eps 0), learning curves, baselines.
void write_figures(std::ostringstream& md, const VotingArgs& a, const std::vector<VotingSet>& exps,
                   const std::vector<std::string>& vocab, const VotingRuns& r) {
  const auto& runs = r.wm;
  const auto &pct = r.pct, &pct_learn = r.pct_learn;
  md << "\n### Learning curves and weight distributions (Figs. 12-18)\n\n"
     << "Per experiment (seed 1, eps 0): top row, the conjunctive weights of W = 1, 2, 3 in unit order "
        "(the paper's upper plots; most units never change from 0.25); bottom row, the learning "
        "curves over the 80 training trials (correct, sliding mean over 25 trials) of the WM, the "
        "perceptron (prediction before each update) and the SVM (trained on the trials before), and "
        "the perceptron's weights per percept (Fig. 15).\n\n";
  const char* slug[3] = {"exp2", "exp3", "exp4"};
  for (size_t e = 0; e < exps.size(); ++e) {
    std::vector<cv::Mat> panels;
    for (int W = 1; W <= 3; ++W) {
      const auto& rs = runs[e][size_t((W - 1) * 2)];
      plot::PlotOptions po2 = panel(exps[e].name + ": WM weights, W = " + std::to_string(W) +
                                        (rs.totals.empty() ? " (not run: too many units)" : ""),
                                    "conjunctive unit", "weight");
      plot::Series s;
      s.y = rs.conj_weights;
      s.thickness = 1;
      s.bars = rs.conj_weights.size() <= 200;
      panels.push_back(plot::line_plot(po2, {s}));
    }
    {
      plot::PlotOptions po2 = panel(exps[e].name + ": learning curves (window 25)", "training trial", "share correct");
      po2.ymin = 0, po2.ymax = 1.05;
      po2.legend_bottom = true;
      std::vector<plot::Series> ss;
      for (int W = 1; W <= 3; ++W) {
        plot::Series s;
        s.label = "WM W=" + std::to_string(W);
        s.y = runs[e][size_t((W - 1) * 2)].first.train_curve;
        s.colour = plot::palette(size_t(W - 1));
        ss.push_back(s);
      }
      plot::Series sp;
      sp.label = "perceptron";
      sp.y = pct[e].train_curve;
      sp.colour = plot::palette(3);
      ss.push_back(sp);
      auto vo = voting_options(vocab, 1, 0, a.alpha, 1);
      plot::Series sv;
      sv.label = "SVM";
      sv.y = wm::sliding_mean(svm_online_correct(exps[e].data.images, vo), 25);
      sv.colour = plot::palette(4);
      ss.push_back(sv);
      panels.push_back(plot::line_plot(po2, ss));
      // Perceptron weights (Fig. 15).
      const auto w = perceptron_weights(exps[e].data.images, vo);
      plot::PlotOptions pw = panel(exps[e].name + ": perceptron weights", "percept index (table above, from 0)", "weight");
      plot::Series sb;
      sb.y = w;
      sb.bars = true;
      sb.colour = plot::palette(3);
      panels.push_back(plot::line_plot(pw, {sb}));
      // Perceptron test performance over the test trials when learning (Fig. 17).
      plot::PlotOptions pt = panel(exps[e].name + ": test trials, sliding mean 100", "test trial", "share correct");
      pt.ymin = 0, pt.ymax = 1.05;
      pt.legend_bottom = true;
      std::vector<plot::Series> st;
      for (int W = 1; W <= 3; ++W) {
        plot::Series s;
        s.label = "WM W=" + std::to_string(W);
        s.y = wm::sliding_mean(runs[e][size_t((W - 1) * 2)].first.test_correct, 100);
        s.colour = plot::palette(size_t(W - 1));
        s.thickness = 1;
        st.push_back(s);
      }
      plot::Series s2;
      s2.label = "perceptron (learning)";
      s2.y = wm::sliding_mean(pct_learn[e].test_correct, 100);
      s2.colour = plot::palette(3);
      s2.thickness = 1;
      st.push_back(s2);
      panels.push_back(plot::line_plot(pt, st));
    }
    // Layout: 3 weight panels, then learning curve, perceptron weights, test curve.
    const std::string file = a.image_prefix + slug[e] + ".png";
    plot::write_png(a.images + "/" + file, plot::tile(panels, 3));
    md << "![" << exps[e].name << "](images/" << file << ")\n\n";
  }
}

// Exp 3 with the distractor share varied (re-rendered in memory), on percepts and on
// ground-truth chunks.
void write_distractor_variants(std::ostringstream& md, const VotingArgs& a, const std::vector<VotingSet>& exps,
                               const std::vector<std::string>& vocab, const PerceptNames& names,
                               pipeline::Perceiver& perceiver, const pipeline::PerceiveOptions& po) {
  md << "### Experiment 3 with the distractor share varied\n\n"
     << "The exp3 plan (seed " << a.exp3_seed << ") re-rendered in memory with the green ball in the "
        "given share of the targets / non-targets (a ball is placed 1.7-4.5 m in front of the camera, "
        "checked to cover >= 0.2% of the frame and to keep the label; the poses, lighting and noise "
        "are the preset's). 80/20 is the preset itself. Correct of 5000, mean (min-max) over seeds 1-"
     << a.seeds << "; GreenBall = share of images with a GreenBall chunk (targets / non-targets). "
        "The rows marked `gt` use ground-truth chunks of the same frames (the control below).\n\n"
     << "| ball in targets / non-targets | GreenBall chunks T / NT | W=1 eps 0 | W=2 eps 0 | W=3 eps 0 | W=1 eps 0.05 | W=2 eps 0.05 | W=3 eps 0.05 | perceptron | SVM |\n"
     << "|---|---|---|---|---|---|---|---|---|---|\n";
  const std::pair<double, double> shares[] = {{0.5, 0.5}, {0.8, 0.2}, {1.0, 0.0}};
  std::vector<std::vector<wm::VotingImage>> variant_gt;
  for (auto [st, sn] : shares) {
    Perceived d;
    std::vector<wm::VotingImage> gt;
    if (st == 0.8 && sn == 0.2) {
      d = exps[1].data;
      gt = ground_truth_images(a.exp3, po.blobs);
    } else {
      std::vector<bool> ts, bs;
      std::vector<cv::Mat> masks;
      const auto frames = render_exp3_variant(a.exp3_seed, st, sn, &ts, &bs, &masks);
      d = perceive_frames(perceiver, frames, ts, bs);
      gt = ground_truth_chunks(masks, ts, po.blobs);
    }
    variant_gt.push_back(gt);
    int bt = 0, bn = 0, nt = 0, nn = 0;
    for (auto& img : d.images) {
      bool has = false;
      for (auto& p : img.percepts) has |= names.by_model_name.at(p).rfind("GreenBall", 0) == 0;
      (img.target ? nt : nn)++;
      (img.target ? bt : bn) += has;
    }
    md << "| " << fmt("%.0f", 100 * st) << "/" << fmt("%.0f", 100 * sn) << " | " << fmt("%.0f%%", 100.0 * bt / nt)
       << " / " << fmt("%.0f%%", 100.0 * bn / nn);
    for (int k = 0; k < 2; ++k)
      for (int W = 1; W <= 3; ++W) md << " | " << run_wm(d.images, vocab, W, kEps[k], a.alpha, a.seeds).cell();
    auto vo = voting_options(vocab, 1, 0, a.alpha, 1);
    vo.learn_during_test = false;
    md << " | " << baselines::run_perceptron_experiment(d.images, vo).test_total << " | "
       << baselines::run_svm_experiment(d.images, vo).test_total << " |\n";
  }
  const auto gvocab = ground_truth_vocab();
  for (size_t v = 0; v < variant_gt.size(); ++v) {
    const auto& gt = variant_gt[v];
    int bt = 0, bn = 0, nt = 0, nn = 0;
    for (auto& img : gt) {
      const bool has = std::find(img.percepts.begin(), img.percepts.end(), "GreenBall") != img.percepts.end();
      (img.target ? nt : nn)++;
      (img.target ? bt : bn) += has;
    }
    md << "| gt " << fmt("%.0f", 100 * shares[v].first) << "/" << fmt("%.0f", 100 * shares[v].second) << " | "
       << fmt("%.0f%%", 100.0 * bt / nt) << " / " << fmt("%.0f%%", 100.0 * bn / nn);
    for (int k = 0; k < 2; ++k)
      for (int W = 1; W <= 3; ++W) md << " | " << run_wm(gt, gvocab, W, kEps[k], a.alpha, a.seeds).cell();
    auto vo = voting_options(gvocab, 1, 0, a.alpha, 1);
    vo.learn_during_test = false;
    md << " | " << baselines::run_perceptron_experiment(gt, vo).test_total << " | "
       << baselines::run_svm_experiment(gt, vo).test_total << " |\n";
  }
  md << "\n";
}

// Control: the voting task on ground-truth chunks (does not depend on the model).
void write_ground_truth_control(std::ostringstream& md, const VotingArgs& a, const pipeline::PerceiveOptions& po) {
  const auto gvocab = ground_truth_vocab();
  PerceptNames ident;
  for (auto& n : gvocab) ident.by_model_name[n] = n;
  const std::string dirs[3] = {a.exp2, a.exp3, a.exp4};
  md << "### Control: the same task on ground-truth chunks\n\n"
     << "The chunks taken from the masks instead of the percepts (each window's majority class, "
        "4-connected blobs of equal class on the same 15/10 grid, one chunk per blob named by its "
        "class, classes 1-9), so the working memory and the baselines are measured on chunk sets "
        "like the paper's (and like WM-SPEC.md's synthetic ones). Same protocol and settings as "
        "Table 6; mean (min-max) over seeds 1-" << a.seeds << ".\n\n"
     << "| | Exp 2 | Exp 3 | Exp 4 |\n|---|---|---|---|\n";
  std::vector<std::vector<wm::VotingImage>> gimgs;
  for (auto& d : dirs) gimgs.push_back(ground_truth_images(d, po.blobs));
  md << "| chunks per image, median |";
  for (auto& g : gimgs) {
    std::vector<double> n;
    for (auto& img : g) n.push_back(double(img.percepts.size()));
    md << " " << fmt("%.0f", util::median(n)) << " |";
  }
  md << "\n";
  std::vector<std::vector<RunStats>> grun(3);
  for (int W = 1; W <= 3; ++W)
    for (int k = 0; k < 2; ++k) {
      md << "| WM W=" << W << " eps " << fmt("%.2f", kEps[k]) << " |";
      for (size_t e = 0; e < 3; ++e) {
        grun[e].push_back(run_wm(gimgs[e], gvocab, W, kEps[k], a.alpha, a.seeds));
        md << " " << grun[e].back().cell() << " |";
      }
      md << "\n";
    }
  md << "| WM W=1 / 2 / 3, eps 0, alpha 1e-4 |";
  for (size_t e = 0; e < 3; ++e) {
    md << " ";
    for (int W = 1; W <= 3; ++W)
      md << (W > 1 ? " / " : "") << fmt("%.0f", run_wm(gimgs[e], gvocab, W, 0.0, 1e-4, a.seeds).mean());
    md << " |";
  }
  md << "\n";
  auto vo = voting_options(gvocab, 1, 0, a.alpha, 1);
  vo.learn_during_test = false;
  md << "| perceptron (frozen) |";
  for (auto& g : gimgs) md << " " << baselines::run_perceptron_experiment(g, vo).test_total << " |";
  md << "\n| SVM |";
  for (auto& g : gimgs) md << " " << baselines::run_svm_experiment(g, vo).test_total << " |";
  md << "\n\nLargest learned weights on ground-truth chunks (seed 1, eps 0):\n\n| exp | W | peak 1 | peak 2 | peak 3 |\n|---|---|---|---|---|\n";
  for (size_t e = 0; e < 3; ++e)
    for (int W = 1; W <= 3; ++W) {
      const auto& codes = grun[e][size_t((W - 1) * 2)].first.top_codes;
      md << "| " << e + 2 << " | " << W;
      for (size_t c = 0; c < 3; ++c)
        md << " | " << (c < codes.size() ? code_text(codes[c], ident) + fmt(" (%.3f)", codes[c].weight) : std::string("-"));
      md << " |\n";
    }
  // Learning curves on ground-truth chunks.
  std::vector<cv::Mat> panels;
  for (size_t e = 0; e < 3; ++e) {
    plot::PlotOptions p = panel("Exp " + std::to_string(e + 2) + ", ground-truth chunks: learning curves", "training trial", "share correct (window 25)");
    p.ymin = 0, p.ymax = 1.05;
    p.legend_bottom = true;
    std::vector<plot::Series> ss;
    for (int W = 1; W <= 3; ++W) {
      plot::Series sr;
      sr.label = "WM W=" + std::to_string(W);
      sr.y = grun[e][size_t((W - 1) * 2)].first.train_curve;
      sr.colour = plot::palette(size_t(W - 1));
      ss.push_back(sr);
    }
    auto vo1 = voting_options(gvocab, 1, 0, a.alpha, 1);
    plot::Series sp;
    sp.label = "perceptron";
    sp.y = baselines::run_perceptron_experiment(gimgs[e], vo1).train_curve;
    sp.colour = plot::palette(3);
    ss.push_back(sp);
    plot::Series sv;
    sv.label = "SVM";
    sv.y = wm::sliding_mean(svm_online_correct(gimgs[e], vo1), 25);
    sv.colour = plot::palette(4);
    ss.push_back(sv);
    panels.push_back(plot::line_plot(p, ss));
  }
  for (size_t e = 0; e < 3; ++e) {
    plot::PlotOptions p = panel("Exp " + std::to_string(e + 2) + ", ground-truth chunks: WM weights, W = 2", "conjunctive unit", "weight");
    plot::Series sr;
    sr.y = grun[e][2].conj_weights;
    sr.thickness = 1;
    panels.push_back(plot::line_plot(p, {sr}));
  }
  plot::write_png(a.images + "/" + a.image_prefix + "ground-truth.png", plot::tile(panels, 3));
  md << "\n![ground-truth chunks](images/" << a.image_prefix << "ground-truth.png)\n\n";
}

// Alpha = toolkit default, for the comparison with WM-SPEC.md's second block.
void write_toolkit_alpha(std::ostringstream& md, const VotingArgs& a, const std::vector<VotingSet>& exps,
                         const std::vector<std::string>& vocab) {
  md << "### The toolkit's learning rate (alpha 1e-4), eps 0 / 0.05, mean of seeds 1-" << a.seeds << "\n\n"
     << "| W | Exp 2 ours | Exp 2 toolkit | Exp 3 ours | Exp 3 toolkit | Exp 4 ours | Exp 4 toolkit |\n|---|---|---|---|---|---|---|\n";
  const char* tk4[3][3] = {{"4970 / 4845", "4700 / 4400", "3712 / 3679"},
                           {"4777 / 4761", "4639 / 4535", "4121 / 4044"},
                           {"4832 / 4724", "4774 / 4563", "4961 / 4771"}};
  for (int W = 1; W <= 3; ++W) {
    md << "| " << W;
    for (size_t e = 0; e < 3; ++e)
      md << " | " << fmt("%.0f", run_wm(exps[e].data.images, vocab, W, 0.0, 1e-4, a.seeds).mean()) << " / "
         << fmt("%.0f", run_wm(exps[e].data.images, vocab, W, 0.05, 1e-4, a.seeds).mean()) << " | " << tk4[W - 1][e];
    md << " |\n";
  }
}

// Section 4.3: run time per frame (and the model build when it was built here).
void write_run_time(std::ostringstream& md, const VotingArgs& a, const std::vector<VotingSet>& exps,
                    const std::vector<std::string>& vocab, const VotingRuns& r, pipeline::Perceiver& perceiver,
                    const pipeline::BuildReport& rep) {
  const auto& runs = r.wm;
  Perceived all;
  for (auto& e : exps) {
    auto& d = e.data;
    all.feat_ms.insert(all.feat_ms.end(), d.feat_ms.begin(), d.feat_ms.end());
    all.hist_ms.insert(all.hist_ms.end(), d.hist_ms.begin(), d.hist_ms.end());
    all.gabor_ms.insert(all.gabor_ms.end(), d.gabor_ms.begin(), d.gabor_ms.end());
    all.lab_ms.insert(all.lab_ms.end(), d.lab_ms.begin(), d.lab_ms.end());
    all.blob_ms.insert(all.blob_ms.end(), d.blob_ms.begin(), d.blob_ms.end());
  }
  std::vector<double> wm_ms;
  for (int W = 1; W <= 3; ++W) {
    std::vector<double> v;
    for (size_t e = 0; e < 3; ++e) v.push_back(runs[e][size_t((W - 1) * 2)].first.ms_per_trial);
    wm_ms.push_back(runs[0][size_t((W - 1) * 2)].totals.empty() ? NAN : util::median(v));
  }
  double w4 = 0;
  {
    auto vo = voting_options(vocab, 4, 0.0, a.alpha, 1);
    vo.test_trials = 300;
    w4 = capacity_fits(vocab.size(), 4) ? wm::run_voting_experiment(exps[0].data.images, vo).ms_per_trial : NAN;
  }
  const double feat = util::median(all.feat_ms), lab = util::median(all.lab_ms), blob = util::median(all.blob_ms);
  const bool kp = perceiver.extractor().params().keypoint_units();
  md << "\n## Section 4.3: run time per frame\n\n"
     << "Medians over the 240 frames of exp2-4 (720 x 480, "
     << (kp ? "up to 500 ORB keypoints a frame" : "3337 windows") << "), feature device "
     << perceiver.extractor().device_name() << ", 2 threads for the searches, on the shared 2-core "
        "machine of the run. "
     << (kp ? "Times are wall-clock." : "The HSV / Gabor split is the extractor's own stage timing (device events on OpenCL), "
                                        "the rest wall-clock.")
     << " WM: median ms per trial (one "
        "episode, one tick) of the seed-1, eps-0 runs (median over the three experiments); W = 4 "
        "on Experiment 2 with 300 test trials.\n\n"
     << "| stage | ours (ms) | paper (ms) |\n|---|---|---|\n";
  if (kp) {
    md << "| ORB keypoints and descriptors (the paper: colour histograms + Gabor texture) | " << fmt("%.1f", feat)
       << " | about 11 000 |\n"
       << "| labels: each keypoint's nearest training descriptor (exact) | " << fmt("%.1f", lab) << " | < 2000 |\n";
  } else {
    md << "| HSV colour histograms | " << fmt("%.1f", util::median(all.hist_ms)) << " | < 1000 |\n"
       << "| Gabor texture (filters + window means) | " << fmt("%.1f", util::median(all.gabor_ms)) << " | about 10 000 |\n"
       << "| features total (incl. upload / packing) | " << fmt("%.1f", feat) << " | - |\n"
       << "| labels through the search tree (3337 windows) | " << fmt("%.1f", lab) << " | < 2000 |\n";
  }
  md
     << "| blobs and chunks | " << fmt("%.2f", blob) << " | - |\n"
     << "| segmentation + chunks (features + labels + blobs) | " << fmt("%.1f", feat + lab + blob) << " | about 14 000 |\n"
     << "| WM vote, W = 1 | " << fmt("%.4f", wm_ms[0]) << " | 0.6 |\n"
     << "| WM vote, W = 2 | " << fmt("%.4f", wm_ms[1]) << " | 8 |\n"
     << "| WM vote, W = 3 | " << fmt("%.4f", wm_ms[2]) << " | 1737.5 |\n"
     << "| WM vote, W = 4 | " << fmt("%.4f", w4) << " | > 600 000 |\n"
     << "| whole frame, W = 2 | " << fmt("%.1f", feat + lab + blob + wm_ms[1]) << " | about 18 000 |\n\n"
     << "Ratio paper / ours for segmentation + chunks: " << fmt("%.0f", 14000.0 / (feat + lab + blob)) << " x.\n";
  if (!rep.stages.empty()) {
    md << "\nModel build on the 20 training frames: ";
    for (size_t i = 0; i < rep.stages.size(); ++i)
      md << (i ? ", " : "") << rep.stages[i].name << " " << fmt("%.1f s", rep.stages[i].seconds);
    md << " (" << rep.vectors << " vectors, " << rep.unassigned << " unassigned, tree depth " << rep.tree_depth << ").\n";
  }
}

// Experiments 2-4 through the project's defaults: the chunks build-model's perception gives a
// frame of the model's units (with their areas), and the classifiers build-model trains by
// default for those units (pipeline::apply_unit_defaults), on the paper's 80 training trials.
// They are tested on the test draws of the same schedule (5000 images drawn at random from the
// set): frozen, and for the WM also learning on throughout as in Table 6.
void write_default_classifiers(std::ostringstream& md, const VotingArgs& a, const model::Model& m) {
  pipeline::BuildOptions bo;
  bo.params = m.params;
  pipeline::apply_unit_defaults(bo, true, false);
  bo.perceive.device = a.device;
  pipeline::ClassifierOptions co = bo.classifiers;
  co.train_trials = pipeline::kPaperTrainTrials;
  pipeline::Perceiver perceiver(m, bo.perceive);
  const std::vector<std::string> vocab = m.percept_names();
  const std::vector<double> idf = m.idf_weights();
  const std::string dirs[3] = {a.exp2, a.exp3, a.exp4};
  RunStats wm_frozen[3], wm_learning[3], pct[3], svm[3];
  std::vector<double> chunks[3];
  int test_trials = 0;
  for (size_t e = 0; e < 3; ++e) {
    const io::LabelTable t = io::read_labels(dirs[e] + "/labels.csv");
    const auto target = t.binary_column("target");
    std::vector<wm::VotingImage> images;
    for (size_t i = 0; i < t.paths.size(); ++i) {
      const pipeline::Perception p = perceiver.perceive(io::load_image(t.paths[i]), t.paths[i]);
      images.push_back({perceiver.chunk_percepts(p), target[i] == 1, pipeline::Perceiver::chunk_areas(p)});
      chunks[e].push_back(double(images.back().percepts.size()));
    }
    for (int sd = 1; sd <= a.seeds; ++sd) {
      pipeline::VotingClassifiers frozen = pipeline::train_voting_classifiers(vocab, images, co, uint64_t(sd), idf);
      wm::Voter learning = frozen.voter;  // the same trained memory, learning on along the test
      wm::VotingOptions vo = pipeline::voting_options(vocab, co, uint64_t(sd));
      vo.train_trials = frozen.trials;
      const wm::VotingSchedule sched = wm::voting_schedule(images, vo);
      test_trials = int(sched.test.size());
      frozen.voter.set_learning(false);
      int w = 0, wl = 0, pc = 0, sv = 0;
      for (size_t i : sched.test) {
        const auto& img = images[i];
        w += frozen.voter.vote(img.percepts, img.areas).target == img.target;
        wl += learning.vote(img.percepts, img.areas).target == img.target;
        learning.feedback(img.target);
        const auto x = baselines::input_vector(img, vocab, co.baseline_input, idf);
        pc += frozen.perceptron.predict(x) == img.target;
        sv += frozen.svm.predict(x) == img.target;
      }
      learning.flush();
      wm_frozen[e].totals.push_back(w);
      wm_learning[e].totals.push_back(wl);
      pct[e].totals.push_back(pc);
      svm[e].totals.push_back(sv);
    }
  }
  md << "\n### The project's default classifiers on the same chunks\n\n"
     << "The classifiers `build-model` trains by default for these units: the WM "
     << co.wm_mode << ", W = " << co.wm_size << ", vote rule " << co.vote_rule()
     << ", the perceptron and the SVM on the " << co.baseline_input << " code, over the chunks of the model's default "
     << "perception (" << (m.params.keypoint_units() ? "one per percept present, with its area" : "blobs with their areas, the "
     + std::to_string(bo.perceive.max_chunks) + " of largest area x idf") << "). "
     << "The paper's protocol otherwise: 80 training trials alternating target / non-target, then " << test_trials
     << " test images drawn at random from the set; frozen after training (the WM also learning on throughout, as in "
        "Table 6). Mean (min-max) over seeds 1-" << a.seeds << " (the seed sets the schedule, the test draws and the WM's "
        "initial weights). Issue 12's goal for the learned percepts: SVM >= 4950, perceptron >= 4900, WM >= 4800.\n\n"
     << "| set | chunks per image (median) | WM frozen | WM learning | perceptron | SVM |\n|---|---|---|---|---|---|\n";
  const char* names[3] = {"Experiment 2", "Experiment 3", "Experiment 4"};
  for (size_t e = 0; e < 3; ++e)
    md << "| " << names[e] << " | " << fmt("%.0f", util::median(chunks[e])) << " | " << wm_frozen[e].cell() << " | "
       << wm_learning[e].cell() << " | " << pct[e].cell() << " | " << svm[e].cell() << " |\n";
}

int run_voting(const VotingArgs& a) {
  util::make_dirs(a.images);
  util::make_dirs(a.work);
  pipeline::BuildReport rep;
  util::Stopwatch build_sw;
  model::Model m;
  if (!a.model.empty() && fs::exists(a.model)) {
    m = model::load_model(a.model);
  } else {
    const std::string out = a.model.empty() ? a.work + "/percepts-model.h5" : a.model;
    const features::FeatureParams paper;  // the paper's windows; a named object, not a temporary (GCC 12
                                          // warns of its strings as maybe uninitialised when inlined)
    m = build(a.train, out, paper, a.device, &rep);
  }
  const double build_s = build_sw.seconds();
  const auto vocab = m.percept_names();
  const pipeline::PerceiveOptions po = paper_perceive(a.device);
  pipeline::Perceiver perceiver(m, po);
  const PerceptNames names = name_percepts(m, perceiver);
  std::vector<VotingSet> exps = {{"Experiment 2", perceive_dir(perceiver, a.exp2)},
                                {"Experiment 3", perceive_dir(perceiver, a.exp3)},
                                {"Experiment 4", perceive_dir(perceiver, a.exp4)}};

  std::ostringstream md;
  write_percepts(md, a, m, rep, build_s, names);
  write_chunks_per_image(md, exps, names);
  const VotingRuns runs = run_tables(exps, vocab, a);
  write_table6(md, a, runs);
  write_table10(md, runs);
  write_default_classifiers(md, a, m);
  write_tables7to9(md, exps, runs, names);
  write_figures(md, a, exps, vocab, runs);
  if (a.variants) write_distractor_variants(md, a, exps, vocab, names, perceiver, po);
  if (a.ground_truth_control) write_ground_truth_control(md, a, po);
  write_toolkit_alpha(md, a, exps, vocab);
  write_run_time(md, a, exps, vocab, runs, perceiver, rep);
  write_text(a.md, md.str());
  return 0;
}

// ------------------------------------------------------------------------------------------
// Real frames: leave-one-out

struct RealArgs {
  std::string data, work, md, device = "auto", title = "Leave-one-out on the real frames";
  features::FeatureParams params;  // the paper's unless --bins / --achromatic
  double min_cluster_size = percepts::ClusterOptions{}.min_cluster_size;
  int seeds = 5;
  int overlays = 6;
};

struct Confusion {
  int tp = 0, fp = 0, tn = 0, fn = 0;
  void add(bool pred, bool truth) { (pred ? (truth ? tp : fp) : (truth ? fn : tn))++; }
  double acc() const { return double(tp + tn) / std::max(1, tp + fp + tn + fn); }
  double prec() const { return tp + fp ? double(tp) / (tp + fp) : NAN; }
  double rec() const { return tp + fn ? double(tp) / (tp + fn) : NAN; }
};

std::string pct_or_dash(double v) { return std::isnan(v) ? std::string("-") : fmt("%.2f", v); }

int run_real(const RealArgs& a) {
  const std::string csv = a.data + "/labels.csv";
  if (!fs::exists(csv)) throw util::InputError("--data: '" + csv + "' does not exist");
  util::make_dirs(a.work);
  const io::LabelTable table = io::read_labels(csv);
  pipeline::BuildReport rep;
  util::Stopwatch sw;
  pipeline::BuildOptions bo;
  bo.images = csv;
  bo.out = a.work + "/real-model.h5";
  bo.device = a.device;
  bo.params = a.params;
  bo.cluster.min_cluster_size = a.min_cluster_size;
  const model::Model m = pipeline::build_model(bo, &rep);
  const double build_s = sw.seconds();
  const auto vocab = m.percept_names();
  const pipeline::PerceiveOptions po = paper_perceive(a.device);
  pipeline::Perceiver perceiver(m, po);
  std::vector<std::vector<std::string>> chunks;
  std::vector<double> nchunks;
  for (const auto& p : table.paths) {
    const auto per = perceiver.perceive(io::load_image(p), p);
    chunks.push_back(perceiver.chunk_percepts(per));
    nchunks.push_back(double(chunks.back().size()));
  }
  std::ostringstream md;
  md << "## " << a.title << "\n\n"
     << table.paths.size() << " frames (" << m.params.describe() << ", min cluster size "
     << a.min_cluster_size << "), percepts learned (unsupervised) from all of them: " << m.percepts.size()
     << " percepts, " << fmt("%.0f%%", 100.0 * double(rep.unassigned) / double(std::max<size_t>(1, rep.vectors)))
     << " of the " << rep.vectors << " training windows unassigned; model built in " << fmt("%.1f", build_s)
     << " s. Chunks per frame: median " << fmt("%.0f", util::median(nchunks)) << " (min "
     << fmt("%.0f", *std::min_element(nchunks.begin(), nchunks.end())) << ", max "
     << fmt("%.0f", *std::max_element(nchunks.begin(), nchunks.end())) << ").\n\n"
     << "For each held-out frame, the classifiers are trained on the other frames with the paper's "
        "protocol (80 training trials alternating target / non-target, cycling through the training "
        "frames of each class), then the held-out frame is classified once with learning off and "
        "eps 0. WM: init 0.25, alpha 0.1, eps 0 in training; accuracy, precision and recall are the "
        "mean over seeds 1-" << a.seeds << " (initial weights), accuracy range in brackets. The "
        "perceptron (alpha 0.1, frozen) and the SVM (linear, C = 1) are deterministic. Precision is "
        "'-' when nothing was called target. 'always non-target' is the majority baseline.\n\n";
  for (const auto& column : table.columns) {
    const auto labels = table.binary_column(column);
    int positives = 0;
    for (int l : labels) positives += l;
    md << "### `" << column << "` (" << positives << " of " << labels.size() << " frames are targets)\n\n"
       << "| classifier | accuracy | precision | recall |\n|---|---|---|---|\n";
    std::vector<wm::VotingImage> all;
    for (size_t i = 0; i < labels.size(); ++i) all.push_back({chunks[i], labels[i] == 1, {}});
    auto loo = [&](auto&& classify) {  // classify(train images, test image) -> bool
      Confusion c;
      for (size_t i = 0; i < all.size(); ++i) {
        std::vector<wm::VotingImage> tr;
        for (size_t j = 0; j < all.size(); ++j)
          if (j != i) tr.push_back(all[j]);
        c.add(classify(tr, all[i]), all[i].target);
      }
      return c;
    };
    for (int W = 1; W <= 3; ++W) {
      double acc = 0, prec = 0, rec = 0, lo = 1, hi = 0;
      int nprec = 0;
      for (int sd = 1; sd <= a.seeds; ++sd) {
        const auto c = loo([&](const std::vector<wm::VotingImage>& tr, const wm::VotingImage& te) {
          const auto vo = voting_options(vocab, W, 0.0, 0.1, uint64_t(sd));
          const auto sched = wm::voting_schedule(tr, vo);
          wm::Voter v(vocab, vo.wm);
          for (size_t k : sched.train) {
            v.vote(tr[k].percepts);
            v.feedback(tr[k].target);
          }
          v.flush();
          v.set_learning(false);
          return v.vote(te.percepts).target;
        });
        acc += c.acc(), rec += c.rec();
        if (!std::isnan(c.prec())) prec += c.prec(), ++nprec;
        lo = std::min(lo, c.acc()), hi = std::max(hi, c.acc());
      }
      md << "| WM W=" << W << " | " << fmt("%.2f", acc / a.seeds) << " (" << fmt("%.2f", lo) << "-" << fmt("%.2f", hi)
         << ") | " << (nprec ? fmt("%.2f", prec / nprec) : std::string("-")) << " | " << fmt("%.2f", rec / a.seeds) << " |\n";
    }
    const auto cp = loo([&](const std::vector<wm::VotingImage>& tr, const wm::VotingImage& te) {
      const auto vo = voting_options(vocab, 1, 0.0, 0.1, 1);
      const auto sched = wm::voting_schedule(tr, vo);
      baselines::Perceptron p(vocab);
      for (size_t k : sched.train) p.train(baselines::presence_vector(tr[k].percepts, vocab), tr[k].target);
      return p.predict(baselines::presence_vector(te.percepts, vocab));
    });
    const auto cs = loo([&](const std::vector<wm::VotingImage>& tr, const wm::VotingImage& te) {
      const auto vo = voting_options(vocab, 1, 0.0, 0.1, 1);
      const auto sched = wm::voting_schedule(tr, vo);
      std::vector<std::vector<double>> xs;
      std::vector<bool> ys;
      for (size_t k : sched.train) {
        xs.push_back(baselines::presence_vector(tr[k].percepts, vocab));
        ys.push_back(tr[k].target);
      }
      baselines::LinearSvm s(vocab);
      s.train(xs, ys);
      return s.predict(baselines::presence_vector(te.percepts, vocab));
    });
    Confusion base;
    for (auto& img : all) base.add(false, img.target);
    for (auto& [name, c] : std::vector<std::pair<std::string, Confusion>>{{"perceptron", cp}, {"SVM", cs}, {"always non-target", base}})
      md << "| " << name << " | " << fmt("%.2f", c.acc()) << " | " << pct_or_dash(c.prec()) << " | " << pct_or_dash(c.rec()) << " |\n";
    md << "\n";

    // Overlays: a WM (W = 2) trained on every frame, run over the frames; a few written.
    model::Model mm = m;
    pipeline::ClassifierOptions co;
    co.labels_csv = csv;
    co.target_column = column;
    co.wm_size = 2;
    co.wm_mode = "faithful";  // the paper's WM, as in the tables above
    co.train_trials = pipeline::kPaperTrainTrials;
    pipeline::train_classifiers(mm, co, po, 1, io::OnBadImage::Fail);
    pipeline::RuntimeOptions ro;
    ro.perceive = po;
    pipeline::Runtime rt(std::move(mm), ro);
    const std::string odir = a.work + "/overlays-" + column;
    util::make_dirs(odir);
    int written = 0;
    for (size_t i = 0; i < table.paths.size() && written < a.overlays; ++i) {
      // Every target frame and every seventh other frame, up to the limit.
      if (!(labels[i] == 1 || i % 7 == 0)) continue;
      const cv::Mat img = io::load_image(table.paths[i]);
      const auto r = rt.process(img, table.paths[i], labels[i] == 1);
      std::string stem = table.files[i];
      std::replace(stem.begin(), stem.end(), '/', '_');
      cv::imwrite(odir + "/" + fs::path(stem).stem().string() + ".png", rt.overlay(img, r));
      ++written;
    }
  }
  write_text(a.md, md.str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-paper", [&] {
    CLI::App app{"The paper's experiments (docs/results/paper-reproduction.md)"};
    app.require_subcommand(1);
    std::string log_level = "quiet";
    app.add_option("--log-level", log_level, "quiet|info|debug");
    Exp1Args e1;
    auto* c1 = app.add_subcommand("exp1", "Experiment 1: window settings x Gabor sets, segmentation error");
    c1->add_option("--train", e1.train, "percepts/train folder")->required();
    c1->add_option("--test", e1.test, "percepts/test folder (with masks/)")->required();
    c1->add_option("--work", e1.work, "folder for temporary models")->required();
    c1->add_option("--md", e1.md, "Markdown fragment to write")->required();
    c1->add_option("--images", e1.images, "folder for the PNGs")->required();
    c1->add_option("--device", e1.device, "auto|opencl|opencl:N|scalar");
    c1->add_option("--windows", e1.windows, "N:M list (Table 2)");
    c1->add_option("--gabor", e1.gabor, "Gabor sets (0 = colour only)");
    VotingArgs v;
    auto* c2 = app.add_subcommand("voting", "Experiments 2-5 and the run-time analysis");
    c2->add_option("--train", v.train, "percepts/train folder")->required();
    c2->add_option("--exp2", v.exp2, "exp2 folder")->required();
    c2->add_option("--exp3", v.exp3, "exp3 folder")->required();
    c2->add_option("--exp4", v.exp4, "exp4 folder")->required();
    c2->add_option("--work", v.work, "folder for the model")->required();
    c2->add_option("--md", v.md, "Markdown fragment to write")->required();
    c2->add_option("--images", v.images, "folder for the PNGs")->required();
    c2->add_option("--model", v.model, "model file: loaded when it exists, else built there");
    c2->add_option("--device", v.device, "auto|opencl|opencl:N|scalar");
    c2->add_option("--title", v.title, "heading of the Markdown fragment");
    c2->add_option("--image-prefix", v.image_prefix, "file-name prefix of the PNGs");
    c2->add_option("--seeds", v.seeds, "seeds per setting")->check(CLI::Range(1, 50));
    c2->add_option("--alpha", v.alpha, "WM learning rate")->check(CLI::Range(1e-9, 10.0));
    c2->add_option("--exp3-seed", v.exp3_seed, "make-hallway seed of the exp3 folder (for the variants)");
    bool no_variants = false;
    c2->add_flag("--no-variants", no_variants, "skip the distractor-share variants");
    bool no_control = false;
    c2->add_flag("--no-control", no_control, "skip the control on ground-truth chunks");
    RealArgs r;
    auto* c3 = app.add_subcommand("real", "Leave-one-out on real labelled frames");
    c3->add_option("--data", r.data, "folder with labels.csv")->required();
    c3->add_option("--work", r.work, "folder for the model and overlays")->required();
    c3->add_option("--md", r.md, "Markdown fragment to write")->required();
    c3->add_option("--device", r.device, "auto|opencl|opencl:N|scalar");
    c3->add_option("--seeds", r.seeds, "WM seeds")->check(CLI::Range(1, 50));
    c3->add_option("--overlays", r.overlays, "overlays per target column")->check(CLI::Range(0, 1000));
    c3->add_option("--title", r.title, "heading of the Markdown fragment");
    features::add_histogram_options(*c3, r.params);
    c3->add_option("--min-cluster-size", r.min_cluster_size, "condensed rule: smallest percept (fraction)");
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "bench-paper", rc)) return rc;
    util::set_log_level(log_level);
    v.variants = !no_variants;
    v.ground_truth_control = !no_control;
    if (c1->parsed()) return run_exp1(e1);
    if (c2->parsed()) return run_voting(v);
    if (c3->parsed()) return run_real(r);
    return 2;
  });
}
