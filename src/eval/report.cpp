// write_report: the markdown report and the two figures of an evaluation.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "eval/evaluate.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/plot.hpp"

namespace wmscene::eval {

namespace {

std::string f2(double v) {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

void method_rows(std::ostringstream& md, const std::string& head, const std::vector<MethodResult>& ms) {
  if (ms.empty()) return;
  md << "| " << head << " | balanced accuracy | precision | recall | F1 | PR AUC | TP / FP / TN / FN |\n"
     << "|---|---|---|---|---|---|---|\n";
  for (const auto& m : ms) {
    std::string ba = f2(m.scores.balanced_accuracy);
    if (m.seeds > 1) ba += " (" + f2(m.balanced_accuracy_min) + "-" + f2(m.balanced_accuracy_max) + ")";
    const Confusion& c = m.scores.confusion;
    md << "| `" << m.name << "` | " << ba << " | " << f2(m.scores.precision) << " | " << f2(m.scores.recall) << " | "
       << f2(m.scores.f1) << " | " << f2(m.scores.pr_auc) << " | " << c.tp << " / " << c.fp << " / " << c.tn << " / "
       << c.fn << (m.seeds > 1 ? " (seed 1)" : "") << " |\n";
  }
  md << "\n";
}

// The PR curve as a step line: from (0, first precision) through every point.
plot::Series pr_series(const MethodResult& m, size_t colour, int thickness) {
  plot::Series s;
  s.label = m.name;
  s.colour = plot::palette(colour);
  s.thickness = thickness;
  double r0 = 0;
  for (const auto& p : m.curve.points) {
    s.x.push_back(r0), s.y.push_back(p.precision);
    s.x.push_back(p.recall), s.y.push_back(p.precision);
    r0 = p.recall;
  }
  return s;
}

cv::Mat pr_panel(const TargetResult& t) {
  plot::PlotOptions po;
  po.width = 560, po.height = 380;
  po.title = t.column + ": precision-recall (frozen classifiers, peers)";
  po.xlabel = "recall";
  po.ylabel = "precision";
  po.xmin = 0, po.xmax = 1, po.ymin = 0, po.ymax = 1.02;
  po.legend_bottom = true;
  std::vector<plot::Series> series;
  size_t c = 0;
  for (const auto& m : t.classifiers) series.push_back(pr_series(m, c++, 2));
  for (const auto& m : t.peers) series.push_back(pr_series(m, c++, 1));
  return plot::line_plot(po, series);
}

// Rows: the truth, then every method; a column per scored frame. Dark = target, light =
// non-target; a red frame marks a decision that differs from the truth.
cv::Mat decision_strip(const TargetResult& t) {
  std::vector<std::pair<std::string, const std::vector<bool>*>> rows{{"truth", &t.truth}};
  for (const auto& m : t.classifiers) rows.push_back({m.name, &m.decisions});
  for (const auto& m : t.learned) rows.push_back({m.name + " learn", &m.decisions});
  for (const auto& m : t.peers) rows.push_back({m.name, &m.decisions});
  const int n = static_cast<int>(t.truth.size());
  const int label_w = 130, cell_h = 16, top = 26;
  const int cell_w = std::max(3, std::min(16, 900 / std::max(1, n)));
  cv::Mat img(top + cell_h * int(rows.size()) + 8, label_w + cell_w * n + 10, CV_8UC3, cv::Scalar(255, 255, 255));
  plot::detail::text(img, t.column + ": decisions along the scored frames (dark = target, red = wrong)", {6, 17}, 0.42);
  for (size_t r = 0; r < rows.size(); ++r) {
    const int y = top + cell_h * int(r);
    plot::detail::text(img, rows[r].first, {6, y + cell_h - 4}, 0.38);
    for (int i = 0; i < n; ++i) {
      const bool d = (*rows[r].second)[size_t(i)], truth = t.truth[size_t(i)];
      const cv::Rect cell(label_w + i * cell_w, y + 1, cell_w - 1, cell_h - 2);
      cv::rectangle(img, cell, d ? cv::Scalar(90, 60, 20) : cv::Scalar(225, 215, 205), cv::FILLED);
      if (r > 0 && d != truth) cv::rectangle(img, cell, cv::Scalar(30, 30, 220), std::max(1, std::min(2, cell_w / 4)));
    }
  }
  return img;
}

}  // namespace

std::string decisions_csv(const EvaluationResult& r) {
  std::ostringstream csv;
  csv << "target,frame,file,truth,group,method,decision,score\n";
  for (const auto& t : r.targets) {
    const std::pair<const char*, const std::vector<MethodResult>*> groups[] = {
        {"classifier", &t.classifiers}, {"learn", &t.learned}, {"peer", &t.peers}};
    for (const auto& [group, methods] : groups)
      for (const auto& m : *methods)
        for (size_t i = 0; i < t.truth.size(); ++i) {
          char score[32];
          const double v = i < m.values.size() ? m.values[i] : std::nan("");
          std::snprintf(score, sizeof score, "%.9g", v);
          csv << io::csv_field(t.column) << ',' << i << ',' << io::csv_field(i < r.scored_files.size() ? r.scored_files[i] : "")
              << ',' << int(t.truth[i]) << ',' << group << ',' << io::csv_field(m.name) << ','
              << (i < m.decisions.size() ? std::to_string(int(m.decisions[i])) : "") << ',' << (std::isnan(v) ? "nan" : score)
              << '\n';
        }
  }
  return csv.str();
}

void write_report(const EvaluationResult& r, const std::string& dir, const std::string& command) {
  util::make_dirs(dir);
  std::ostringstream md;
  md << "# Place recognition: " << r.protocol << "\n\n";
  if (!command.empty()) md << "Made by `" << command << "`.\n\n";
  md << "Settings: " << r.settings << ".\n\n"
     << "| | |\n|---|---|\n"
     << "| scored frames | " << r.scored_files.size() << " |\n"
     << "| margin frames (not scored) | " << r.margin_files.size() << " |\n"
     << "| models | " << r.models << " (percepts learned from " << r.percept_frames << " frames"
     << (r.models > 1 ? " each fold" : "") << ") |\n"
     << "| percepts | " << r.percepts << (r.models > 1 ? " (first model; mean " + f2(r.percepts_mean) + ")" : "") << " |\n"
     << "| units (windows or keypoints) of the scored frames left unassigned | " << f2(100 * r.unassigned) << "% |\n"
     << "| chunks a frame | median " << f2(r.chunks_median) << ", mean " << f2(r.chunks_mean) << " |\n"
     << "| ms a frame (median) | features " << f2(r.features_ms) << ", labels " << f2(r.labels_ms) << ", blobs "
     << f2(r.blobs_ms) << ", WM vote";
  for (double v : r.vote_ms) md << " " << f2(v);
  md << "; total " << f2(r.ms_per_frame) << " |\n"
     << "| run | " << f2(r.seconds) << " s |\n\n";
  md << "Where the time went: ";
  for (size_t i = 0; i < r.stages.size(); ++i) md << (i ? "; " : "") << r.stages[i].name << " " << f2(r.stages[i].seconds) << " s";
  md << ".\n\n";
  for (const auto& n : r.notes) md << "* " << n << "\n";
  if (!r.notes.empty()) md << "\n";
  md << "Scores: balanced accuracy = (recall + specificity) / 2; PR AUC = average precision of the score behind each "
        "decision (WM: the margin of its sum or joint vote, else selected _L minus _NL chunks; perceptron: its output; SVM: its margin; peers: best target "
        "similarity minus best non-target similarity). A WM row is the mean over its seeds (range of the balanced "
        "accuracy in brackets). '-' = undefined (no positive decision, or no target frame).\n\n";
  for (const auto& t : r.targets) {
    md << "## `" << t.column << "`\n\n"
       << std::count(t.truth.begin(), t.truth.end(), true) << " of " << t.truth.size()
       << " scored frames are targets; trained on " << t.train_targets << " target and " << t.train_others
       << " other frames" << (r.protocol.rfind("leave", 0) == 0 ? " (less the held-out one)" : "") << ".\n\n";
    const LandmarkPercept& lm = t.landmark;
    md << "Landmark percept (the percept whose presence best separates each split's training targets from the other "
          "training frames): present in "
       << f2(100 * lm.test_target()) << "% of the scored targets and " << f2(100 * lm.test_other())
       << "% of the other scored frames (goal >= 75% / <= 20%: " << (lm.meets_goal() ? "met" : "not met")
       << "); in training " << f2(100 * lm.train_target) << "% / " << f2(100 * lm.train_other) << "%.\n\n";
    method_rows(md, "classifier (frozen)", t.classifiers);
    method_rows(md, "classifier (learning online, --learn)", t.learned);
    method_rows(md, "peer", t.peers);
  }
  if (r.masks) {
    const MaskQuality& q = *r.masks;
    auto pct = [](double v) { return f2(100 * v) + "%"; };
    auto in = [](const std::vector<int>& ids, int id) { return std::find(ids.begin(), ids.end(), id) != ids.end(); };
    auto met = [](bool ok) { return ok ? std::string("met") : std::string("not met"); };
    md << "## Percepts against the masks\n\n"
       << "Each scored unit's class is the majority class of its mask pixels (a window's pixels; a keypoint's 15 x 15 "
          "square). A percept's purity for a class: the share of its scored units of that class, within its model. "
          "Pure coverage: the share of a class's units in a percept >= 80% pure for it. Best percept: the pure one "
          "holding most of the class (else the one holding most, not pure)"
       << (q.models > 1 ? "; its purity and coverage are means over the " + std::to_string(q.models) + " models" : "")
       << ".\n\n"
       << q.units << " units, " << pct(q.unassigned_share()) << " unassigned (goal <= 20%: " << met(q.unassigned_goal())
       << ").\n\n"
       << "| class | units | share | unassigned | pure coverage | best percept purity | best percept coverage | goal |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (const auto& c : q.classes) {
      std::string goal;
      if (in(paper_mask_classes(), c.id)) goal = "pure coverage >= 70%: " + met(c.pure_coverage_met());
      if (in(landmark_mask_classes(), c.id)) goal += "; a pure percept >= 50%: " + met(q.landmark_goal(c.id));
      md << "| " << c.name << " | " << c.units << " | " << pct(q.units ? double(c.units) / double(q.units) : 0.0) << " | "
         << pct(c.unassigned_share()) << " | " << pct(c.pure_coverage()) << " | " << pct(c.best_purity)
         << (c.best_pure ? "" : " (not pure)") << " | " << pct(c.best_coverage) << " | " << goal << " |\n";
    }
    md << "\nGoals: unassigned <= 20% " << met(q.unassigned_goal()) << "; pure coverage >= 70% (each of classes 1-6 "
       << "present) " << met(q.pure_coverage_goal()) << "; one percept >= 80% pure holding >= 50% of";
    for (size_t i = 0; i < landmark_mask_classes().size(); ++i) {
      const int id = landmark_mask_classes()[i];
      md << (i ? ", " : " ") << mask_class_name(id) << " " << met(q.landmark_goal(id));
    }
    md << ".\n\n";
  }
  md << "Figures: `pr-curves.png` (precision-recall per target), `decisions.png` (the decisions along the scored frames); "
     << "every decision and score per frame in `decisions.csv`.\n\n"
     << "Scored frames, in order: ";
  for (size_t i = 0; i < r.scored_files.size(); ++i) md << (i ? ", " : "") << r.scored_files[i];
  md << ".\n";
  util::write_file_atomically(dir + "/report.md", md.str());
  util::write_file_atomically(dir + "/decisions.csv", decisions_csv(r));

  std::vector<cv::Mat> panels, strips;
  for (const auto& t : r.targets) {
    panels.push_back(pr_panel(t));
    strips.push_back(decision_strip(t));
  }
  plot::write_png(dir + "/pr-curves.png", plot::tile(panels, 2));
  int w = 0, h = 0;
  for (const auto& s : strips) w = std::max(w, s.cols), h += s.rows;
  cv::Mat all(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  int y = 0;
  for (const auto& s : strips) {
    s.copyTo(all(cv::Rect(0, y, s.cols, s.rows)));
    y += s.rows;
  }
  plot::write_png(dir + "/decisions.png", all);
}

}  // namespace wmscene::eval
