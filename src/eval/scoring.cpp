#include "eval/scoring.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "util/error.hpp"

namespace wmscene::eval {

namespace {
double ratio(int64_t a, int64_t b) { return b > 0 ? double(a) / double(b) : NAN; }
}  // namespace

double Confusion::accuracy() const { return ratio(tp + tn, total()); }
double Confusion::precision() const { return ratio(tp, tp + fp); }
double Confusion::recall() const { return ratio(tp, tp + fn); }
double Confusion::specificity() const { return ratio(tn, tn + fp); }
double Confusion::balanced_accuracy() const { return (recall() + specificity()) / 2; }
double Confusion::f1() const { return ratio(2 * tp, 2 * tp + fp + fn); }

PrCurve precision_recall(const std::vector<double>& scores, const std::vector<bool>& truth) {
  util::require(scores.size() == truth.size(), "precision_recall", "scores and truth differ in size");
  for (double s : scores) util::require(!std::isnan(s), "precision_recall", "a score is NaN");
  std::vector<size_t> order(scores.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return scores[a] > scores[b]; });
  const int64_t positives = std::count(truth.begin(), truth.end(), true);
  PrCurve c;
  if (positives == 0) {
    c.average_precision = NAN;
    return c;
  }
  int64_t tp = 0, fp = 0;
  double last_recall = 0;
  for (size_t k = 0; k < order.size();) {
    const double t = scores[order[k]];
    for (; k < order.size() && scores[order[k]] == t; ++k) (truth[order[k]] ? tp : fp)++;
    PrPoint p;
    p.threshold = t;
    p.precision = double(tp) / double(tp + fp);
    p.recall = double(tp) / double(positives);
    c.average_precision += (p.recall - last_recall) * p.precision;
    last_recall = p.recall;
    c.points.push_back(p);
  }
  return c;
}

Scores score(const std::vector<bool>& decisions, const std::vector<double>& scores, const std::vector<bool>& truth) {
  util::require(decisions.size() == truth.size(), "score", "decisions and truth differ in size");
  Scores s;
  for (size_t i = 0; i < truth.size(); ++i) s.confusion.add(decisions[i], truth[i]);
  s.balanced_accuracy = s.confusion.balanced_accuracy();
  s.precision = s.confusion.precision();
  s.recall = s.confusion.recall();
  s.f1 = s.confusion.f1();
  s.pr_auc = precision_recall(scores, truth).average_precision;
  return s;
}

}  // namespace wmscene::eval
