// The results of an evaluation: a method's scores from its accumulator, the settings line, and
// EvaluationResult as JSON and as a readable table.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "eval/evaluate_internal.hpp"

namespace wmscene::eval {

namespace {

double mean_defined(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v)
    if (!std::isnan(x)) s += x, ++n;
  return n ? s / n : NAN;
}

std::string fmt(const char* f, double v) {
  if (std::isnan(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

nlohmann::json num(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

nlohmann::json method_json(const MethodResult& m) {
  nlohmann::json j = {{"balanced_accuracy", num(m.scores.balanced_accuracy)},
                      {"precision", num(m.scores.precision)},
                      {"recall", num(m.scores.recall)},
                      {"f1", num(m.scores.f1)},
                      {"pr_auc", num(m.scores.pr_auc)}};
  if (m.seeds > 1) {
    j["seeds"] = m.seeds;
    j["balanced_accuracy_min"] = num(m.balanced_accuracy_min);
    j["balanced_accuracy_max"] = num(m.balanced_accuracy_max);
  }
  const Confusion& c = m.scores.confusion;
  j["confusion"] = {{"tp", c.tp}, {"fp", c.fp}, {"tn", c.tn}, {"fn", c.fn}};
  return j;
}

nlohmann::json masks_json(const MaskQuality& q) {
  nlohmann::json classes = nlohmann::json::object();
  for (const auto& c : q.classes)
    classes[c.name] = {{"id", c.id},
                       {"units", c.units},
                       {"unassigned", c.unassigned_share()},
                       {"pure_coverage", c.pure_coverage()},
                       {"best", {{"purity", c.best_purity}, {"coverage", c.best_coverage}, {"pure", c.best_pure}}}};
  nlohmann::json goals = {{"unassigned_at_most_20pct", q.unassigned_goal()},
                          {"pure_coverage_at_least_70pct", q.pure_coverage_goal()}};
  bool all = q.unassigned_goal() && q.pure_coverage_goal();
  for (int id : landmark_mask_classes()) {
    goals[mask_class_name(id) + "_pure_percept_50pct"] = q.landmark_goal(id);
    all = all && q.landmark_goal(id);
  }
  goals["all"] = all;
  return {{"units", q.units}, {"unassigned", q.unassigned_share()}, {"models", q.models}, {"classes", classes},
          {"goals", goals}};
}

std::string met(bool ok) { return ok ? "met" : "not met"; }

}  // namespace

namespace detail {

MethodResult method_result(const std::string& name, const Accumulator& a, const std::vector<bool>& truth) {
  MethodResult r;
  r.name = name;
  r.seeds = static_cast<int>(a.decisions.size());
  std::vector<double> ba, pr, re, f1, ap;
  for (size_t s = 0; s < a.decisions.size(); ++s) {
    const Scores sc = score(a.decisions[s], a.values[s], truth);
    if (s == 0) r.scores = sc;
    ba.push_back(sc.balanced_accuracy), pr.push_back(sc.precision), re.push_back(sc.recall);
    f1.push_back(sc.f1), ap.push_back(sc.pr_auc);
  }
  r.scores.balanced_accuracy = mean_defined(ba);
  r.scores.precision = mean_defined(pr);
  r.scores.recall = mean_defined(re);
  r.scores.f1 = mean_defined(f1);
  r.scores.pr_auc = mean_defined(ap);
  r.balanced_accuracy_min = *std::min_element(ba.begin(), ba.end());
  r.balanced_accuracy_max = *std::max_element(ba.begin(), ba.end());
  r.decisions = a.decisions.front();
  r.values = a.values.front();
  r.curve = precision_recall(r.values, truth);
  return r;
}

std::string describe_settings(const EvaluateOptions& o, const features::FeatureParams& params) {
  std::ostringstream s;
  s << params.describe();
  if (!o.model.empty()) s << ", percepts of " << o.model;
  else {
    s << ", cut " << o.build.cluster.rule;
    if (o.build.cluster.rule == "condensed") {
      if (o.build.cluster.min_cluster_rows > 0) s << " min cluster rows " << o.build.cluster.min_cluster_rows;
      else s << " min cluster size " << o.build.cluster.min_cluster_size;
      if (params.keypoint_units()) {
        s << " reach " << o.build.cluster.join_factor << " x core edge";
        if (o.build.match_ratio_used() > 0) s << " match ratio " << o.build.match_ratio_used();
        if (o.build.landmarks.enabled())
          s << " landmark groups share " << o.build.landmarks.min_share << " radius " << o.build.landmarks.radius;
      }
      else s << " join " << o.build.cluster.join;
      if (o.build.cluster.join == "gate") s << " unassigned " << o.build.cluster.unassigned;
      if (o.build.cluster.epsilon > 0) s << " epsilon " << o.build.cluster.epsilon;
    }
    else s << " K " << o.build.cluster.clusters;
    if (o.build.max_df < 1.0) s << ", max df " << o.build.max_df;
    if (o.build.min_persistence > 0) s << ", min persistence " << o.build.min_persistence;
    if (o.build.core_k > 0) s << ", core k " << o.build.core_k;
    if (o.build.mst != "exact") s << ", mst " << o.build.mst << " k " << o.build.mst_k;
  }
  s << "; WM " << o.classifier.wm_mode << " alpha " << o.classifier.alpha << " epsilon " << o.classifier.epsilon << " init " << o.classifier.init_mean
    << " trials " << (o.classifier.train_trials > 0 ? std::to_string(o.classifier.train_trials) : std::string("auto")) << (o.classifier.separate_start_unit ? " separate start unit" : "")
    << (o.classifier.wm_area_levels > 1 ? " area levels " + std::to_string(o.classifier.wm_area_levels) : "")
    ;
  if (!std::isnan(o.classifier.test_prior())) s << " test prior " << o.classifier.test_prior();
  if (o.classifier.wm_or_code != "none") s << " OR code " << o.classifier.wm_or_code;
  if (o.classifier.vote_rule() != "count") s << " vote " << o.classifier.vote_rule();
  if (o.classifier.full_information() && o.classifier.vote_rule() != "joint") s << " full information";  // joint replaces it
  if (o.classifier.vote_rule() != "count") s << " threshold " << o.classifier.wm_threshold;  // count: no margin
  if (o.classifier.vote_rule() == "joint") {
    if (o.classifier.wm_solver == "lstd") s << " least-squares TD ridge " << o.classifier.wm_ridge;
    else s << " online TD";
    if (o.classifier.wm_mean != "frame") s << " mean over the chunks";
  }
  s << ", seeds " << o.wm_seeds << "; baselines on " << o.classifier.baseline_input;
  if (o.classifier.baseline_threshold != "fitted") s << " thresholds " << o.classifier.baseline_threshold;
  if (o.classifier.svm_c != 1.0) s << " SVM C " << o.classifier.svm_c;
  if (o.learn && o.online_perceptron != "balanced") s << ", online perceptron " << o.online_perceptron;
  if (o.build.perceive.max_chunks > 0) s << ", max chunks " << o.build.perceive.max_chunks;
  if (o.build.perceive.blobs.merge_percepts) s << ", chunks percepts";
  if (o.build.perceive.blobs.min_blob_size > 1) s << ", min blob " << o.build.perceive.blobs.min_blob_size;
  return s.str();
}

}  // namespace detail

nlohmann::json EvaluationResult::to_json() const {
  nlohmann::json j;
  j["protocol"] = protocol;
  j["settings"] = settings;
  j["scored_frames"] = scored_files.size();
  j["margin_frames"] = margin_files.size();
  j["models"] = models;
  j["percepts"] = percepts;
  j["percepts_mean"] = percepts_mean;
  j["unassigned"] = unassigned;
  j["chunks_per_frame"] = {{"median", chunks_median}, {"mean", chunks_mean}};
  j["ms_per_frame"] = {{"features", features_ms}, {"labels", labels_ms}, {"blobs", blobs_ms}, {"vote", vote_ms},
                       {"total", ms_per_frame}};
  j["seconds"] = seconds;
  nlohmann::json st = nlohmann::json::object();
  for (const auto& s : stages) st[s.name] = s.seconds;
  j["stages"] = st;
  j["notes"] = notes;
  nlohmann::json targets_j = nlohmann::json::object();
  for (const auto& t : targets) {
    nlohmann::json tj;
    tj["frames"] = t.truth.size();
    tj["targets"] = std::count(t.truth.begin(), t.truth.end(), true);
    tj["unassigned"] = unassigned;
    tj["chunks_per_frame"] = chunks_median;
    nlohmann::json c = nlohmann::json::object(), l = nlohmann::json::object(), p = nlohmann::json::object();
    for (const auto& m : t.classifiers) c[m.name] = method_json(m);
    for (const auto& m : t.learned) l[m.name] = method_json(m);
    for (const auto& m : t.peers) p[m.name] = method_json(m);
    tj["classifiers"] = c;
    const LandmarkPercept& lm = t.landmark;
    tj["landmark_percept"] = {{"percepts", lm.names},
                              {"train_target_presence", lm.train_target},
                              {"train_other_presence", lm.train_other},
                              {"test_target_presence", lm.test_target()},
                              {"test_other_presence", lm.test_other()},
                              {"meets_goal", lm.meets_goal()}};
    if (!t.learned.empty()) tj["learn"] = l;
    tj["peers"] = p;
    targets_j[t.column] = tj;
  }
  j["targets"] = targets_j;
  j["masks"] = masks ? masks_json(*masks) : nlohmann::json(nullptr);
  return j;
}

std::string EvaluationResult::table() const {
  std::ostringstream s;
  s << "evaluate: " << protocol << ", " << scored_files.size() << " scored frames";
  if (!margin_files.empty()) s << " (" << margin_files.size() << " margin frames not scored)";
  s << "\n  " << settings << "\n  percepts " << percepts;
  if (models > 1) s << " (mean " << fmt("%.1f", percepts_mean) << " over " << models << " models)";
  s << ", unassigned units " << fmt("%.0f%%", 100 * unassigned) << ", chunks a frame median " << fmt("%.0f", chunks_median)
    << ", " << fmt("%.1f", ms_per_frame) << " ms a frame, run " << fmt("%.1f", seconds) << " s\n";
  for (const auto& n : notes) s << "  note: " << n << "\n";
  auto rows = [&](const std::string& head, const std::vector<MethodResult>& ms) {
    if (ms.empty()) return;
    char line[200];
    std::snprintf(line, sizeof line, "  %-22s %-17s %9s %7s %6s %7s\n", head.c_str(), "balanced acc", "precision", "recall",
                  "F1", "PR AUC");
    s << line;
    for (const auto& m : ms) {
      std::string ba = fmt("%.2f", m.scores.balanced_accuracy);
      if (m.seeds > 1) ba += " (" + fmt("%.2f", m.balanced_accuracy_min) + "-" + fmt("%.2f", m.balanced_accuracy_max) + ")";
      std::snprintf(line, sizeof line, "  %-22s %-17s %9s %7s %6s %7s\n", m.name.c_str(), ba.c_str(),
                    fmt("%.2f", m.scores.precision).c_str(), fmt("%.2f", m.scores.recall).c_str(),
                    fmt("%.2f", m.scores.f1).c_str(), fmt("%.2f", m.scores.pr_auc).c_str());
      s << line;
    }
  };
  for (const auto& t : targets) {
    s << "\n" << t.column << ": " << std::count(t.truth.begin(), t.truth.end(), true) << " of " << t.truth.size()
      << " scored frames are targets\n";
    s << "  landmark percept: in " << fmt("%.0f%%", 100 * t.landmark.test_target()) << " of the test targets, "
      << fmt("%.0f%%", 100 * t.landmark.test_other()) << " of the others (goal >= 75% / <= 20%: "
      << (t.landmark.meets_goal() ? "met" : "not met") << "); training " << fmt("%.0f%%", 100 * t.landmark.train_target)
      << " / " << fmt("%.0f%%", 100 * t.landmark.train_other) << "\n";
    rows("classifier (frozen)", t.classifiers);
    rows("classifier (--learn)", t.learned);
    rows("peer", t.peers);
  }
  if (masks) {
    const MaskQuality& q = *masks;
    s << "\npercepts against the masks: " << q.units << " units, unassigned " << fmt("%.0f%%", 100 * q.unassigned_share())
      << " (goal <= 20%: " << met(q.unassigned_goal()) << ")";
    if (q.models > 1) s << "; purity per model, best percept: mean over " << q.models << " models";
    s << "\n";
    char line[200];
    std::snprintf(line, sizeof line, "  %-13s %8s %6s %10s %9s %-22s %s\n", "class", "units", "share", "unassigned",
                  "pure cov", "best percept pur/cov", "goal");
    s << line;
    for (const auto& c : q.classes) {
      std::string goal;
      if (std::find(paper_mask_classes().begin(), paper_mask_classes().end(), c.id) != paper_mask_classes().end())
        goal = std::string("pure cov >= 70% ") + met(c.pure_coverage_met());
      if (std::find(landmark_mask_classes().begin(), landmark_mask_classes().end(), c.id) != landmark_mask_classes().end())
        goal += std::string("; pure percept >= 50% ") + met(q.landmark_goal(c.id));
      const std::string best = fmt("%.0f%%", 100 * c.best_purity) + " / " + fmt("%.0f%%", 100 * c.best_coverage) +
                               (c.best_pure ? "" : " not pure");
      std::snprintf(line, sizeof line, "  %-13s %8zu %6s %10s %9s %-22s %s\n", c.name.c_str(), c.units,
                    fmt("%.0f%%", q.units ? 100.0 * double(c.units) / double(q.units) : 0.0).c_str(),
                    fmt("%.0f%%", 100 * c.unassigned_share()).c_str(), fmt("%.0f%%", 100 * c.pure_coverage()).c_str(),
                    best.c_str(), goal.c_str());
      s << line;
    }
    s << "  goals: unassigned <= 20% " << met(q.unassigned_goal()) << "; pure coverage >= 70% (each of classes 1-6 "
      << "present) " << met(q.pure_coverage_goal()) << "; one percept >= 80% pure holding >= 50% of";
    for (size_t i = 0; i < landmark_mask_classes().size(); ++i) {
      const int id = landmark_mask_classes()[i];
      s << (i ? ", " : " ") << mask_class_name(id) << " " << met(q.landmark_goal(id));
    }
    s << "\n";
  }
  return s.str();
}

}  // namespace wmscene::eval
