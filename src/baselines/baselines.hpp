// Baselines of the paper's Experiment 5 on the binary "percept present" vectors: the sigmoid
// perceptron of eqs. 7-9 and a linear SVM (OpenCV ml::SVM, linear kernel). Same training
// trials and test draws as the working memory (wm::voting_schedule); output > 0.5 is target.
#pragma once
#include <string>
#include <vector>

#include "wm/voting.hpp"

namespace wmscene::baselines {

// x_i = 1 when the image has one or more blobs of percepts[i].
std::vector<double> presence_vector(const std::vector<std::string>& blob_percepts,
                                    const std::vector<std::string>& percepts);
// x_i = the summed areas of the image's chunks of percepts[i] (areas: per chunk, its share of
// the frame's windows): the frame's percept histogram, the code bag-of-words retrieval scores
// (docs/results/percepts.md measured that it carries the place where presence does not).
std::vector<double> area_vector(const std::vector<std::string>& blob_percepts, const std::vector<double>& blob_areas,
                                const std::vector<std::string>& percepts);
// The baselines' input code: "presence" (the paper's Experiment 5), "area" (area_vector) or
// "tfidf" (area_vector weighted by idf per percept, then L2-normalised: bag-of-words'
// TF-IDF vector of the frame's percepts).
void check_input(const std::string& input, const std::string& where);
// The code of an image (InputError when area or tfidf is asked and the image carries no areas,
// or tfidf without one idf weight per percept).
std::vector<double> input_vector(const wm::VotingImage& image, const std::vector<std::string>& percepts,
                                 const std::string& input, const std::vector<double>& idf = {});

struct PerceptronOptions {
  double alpha = 0.1;        // learning rate of eqs. 8-9, > 0
  double init_spread = 0.0;  // initial weights and bias uniform in [-spread, spread]
  uint64_t seed = 1;         // initial weights
  void Check() const;
};

class Perceptron {
 public:
  Perceptron(const std::vector<std::string>& percepts, const PerceptronOptions& o = {});
  double output(const std::vector<double>& x) const;  // eq. 7, sigmoid
  double net(const std::vector<double>& x) const;     // its argument: w . x + bias
  void shift_bias(double d) { bias_ += d; }           // moves the 0.5 threshold (threshold_for)
  bool predict(const std::vector<double>& x) const { return output(x) > 0.5; }
  // eqs. 8-9, the step alpha x step_scale (1: the paper's)
  void train(const std::vector<double>& x, bool label, double step_scale = 1.0);
  const std::vector<double>& weights() const { return w_; }
  double bias() const { return bias_; }
  const std::vector<std::string>& percepts() const { return percepts_; }
  const PerceptronOptions& options() const { return opt_; }
  // A stored perceptron (model/persist.hpp keeps alpha, the percepts, the weights and the
  // bias), checked: alpha, one finite weight per percept, one finite bias; messages name
  // where + field.
  static Perceptron from_stored(double alpha, const std::vector<std::string>& percepts,
                                std::vector<double> weights, const std::vector<double>& bias,
                                const std::string& where);

 private:
  std::vector<std::string> percepts_;
  PerceptronOptions opt_;
  std::vector<double> w_;
  double bias_ = 0.0;
};

struct SvmOptions {
  double c = 1.0;  // penalty C of eq. 10, > 0
  // The coordinates the solver works in: percepts (one column a percept), span (the span of the
  // training vectors, exact: the linear kernel depends only on their dot products; far fewer
  // columns when the vocabulary is larger than the images) or auto (span when there are fewer
  // distinct training vectors than percepts). Not stored: the trained w and b are the same.
  std::string coordinates = "auto";
  void Check() const;
};

// Linear SVM: trained with OpenCV, kept as w . x + b (> 0 = target).
class LinearSvm {
 public:
  LinearSvm(const std::vector<std::string>& percepts, const SvmOptions& o = {});
  // xs: one presence vector per training image. InputError when one class is missing.
  void train(const std::vector<std::vector<double>>& xs, const std::vector<bool>& labels);
  // The same with trial t's vector xs[order[t]] (a trial repeats an image without a copy).
  void train(const std::vector<std::vector<double>>& xs, const std::vector<size_t>& order,
             const std::vector<bool>& labels);
  double decision(const std::vector<double>& x) const;
  bool predict(const std::vector<double>& x) const { return decision(x) > 0; }
  void shift_bias(double d) { b_ += d; }  // moves the 0 threshold (threshold_for)
  const std::vector<double>& weights() const { return w_; }
  double bias() const { return b_; }
  const std::vector<std::string>& percepts() const { return percepts_; }
  const SvmOptions& options() const { return opt_; }
  // A stored SVM (model/persist.hpp), checked as Perceptron::from_stored.
  static LinearSvm from_stored(double c, const std::vector<std::string>& percepts,
                               std::vector<double> weights, const std::vector<double>& bias,
                               const std::string& where);

 private:
  std::vector<std::string> percepts_;
  SvmOptions opt_;
  std::vector<double> w_;
  double b_ = 0.0;
};

// The threshold t on scores that maximises the balanced accuracy of "score > t" against labels:
// a midpoint between two neighbouring distinct scores, or just beyond the extremes; among equal
// balanced accuracies the one nearest `preferred`. InputError unless both classes are present
// and every score is finite. (The baselines' cross-validated threshold, docs/wm.md.)
double balanced_threshold(const std::vector<double>& scores, const std::vector<bool>& labels, double preferred);

struct BaselineResult {
  std::vector<uint8_t> train_correct, test_correct;  // per trial (train: before the update)
  std::vector<double> train_curve;                   // sliding mean (options.window)
  int train_total = 0, test_total = 0;
};

// The perceptron: trained online over the training trials; learning during testing follows
// options.learn_during_test (the spec's toolkit comparison: frozen).
BaselineResult run_perceptron_experiment(const std::vector<wm::VotingImage>& images,
                                         const wm::VotingOptions& options,
                                         const PerceptronOptions& p = {});
// The SVM: trained once on the images of the training trials, then tested.
BaselineResult run_svm_experiment(const std::vector<wm::VotingImage>& images,
                                  const wm::VotingOptions& options, const SvmOptions& s = {});

}  // namespace wmscene::baselines
