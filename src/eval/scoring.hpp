// Scoring of binary place decisions: the confusion matrix and what follows from it (balanced
// accuracy, precision, recall, F1), and the precision-recall curve of a score with its area
// (average precision). Undefined values are NaN: precision without a positive decision,
// recall / balanced accuracy / average precision without a positive (or negative) frame.
#pragma once
#include <cstdint>
#include <vector>

namespace wmscene::eval {

struct Confusion {
  int64_t tp = 0, fp = 0, tn = 0, fn = 0;
  void add(bool predicted, bool truth) { (predicted ? (truth ? tp : fp) : (truth ? fn : tn))++; }
  int64_t total() const { return tp + fp + tn + fn; }
  double accuracy() const;           // (tp + tn) / total
  double precision() const;          // tp / (tp + fp)
  double recall() const;             // tp / (tp + fn), the true-positive rate
  double specificity() const;        // tn / (tn + fp), the true-negative rate
  double balanced_accuracy() const;  // (recall + specificity) / 2
  double f1() const;                 // 2 tp / (2 tp + fp + fn)
};

struct PrPoint {
  double threshold = 0;  // decisions "target" for score >= threshold
  double precision = 0, recall = 0;
};

// Points in order of falling threshold, one per distinct score (tied scores form one step);
// average_precision = sum_k (R_k - R_{k-1}) P_k with R_0 = 0 (the step-wise area under the
// curve, no interpolation).
struct PrCurve {
  std::vector<PrPoint> points;
  double average_precision = 0;
};

// scores and truth: one per frame, same size (InputError otherwise). NaN scores are refused.
PrCurve precision_recall(const std::vector<double>& scores, const std::vector<bool>& truth);

struct Scores {
  Confusion confusion;
  double balanced_accuracy = 0, precision = 0, recall = 0, f1 = 0, pr_auc = 0;
};

// decisions, scores and truth: one per frame, same size.
Scores score(const std::vector<bool>& decisions, const std::vector<double>& scores, const std::vector<bool>& truth);

}  // namespace wmscene::eval
