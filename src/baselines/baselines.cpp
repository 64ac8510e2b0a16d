#include "baselines/baselines.hpp"

#include <algorithm>
#include <tuple>
#include <unordered_map>
#include <string_view>
#include <limits>

#include <cmath>
#include <opencv2/ml.hpp>

#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::baselines {

namespace {
void check_x(const std::vector<double>& x, size_t k, const std::string& what) {
  util::require(x.size() == k, what,
                "vector has " + std::to_string(x.size()) + " values, expected " + std::to_string(k));
}
void require_finite_n(const std::vector<double>& v, size_t n, const std::string& name, const std::string& where) {
  util::require(v.size() == n, where + " " + name,
                "has " + std::to_string(v.size()) + " values, expected " + std::to_string(n));
  for (double d : v) util::require(std::isfinite(d), where + " " + name, "value is not finite");
}
std::vector<std::string> vocab(const wm::VotingOptions& o, const std::vector<wm::VotingImage>& im) {
  return o.percepts.empty() ? wm::percept_vocabulary(im) : o.percepts;
}

// Each chunk's percept's (first) position in the vocabulary: one pass over the vocabulary with a
// hash of the chunks' names, not a search a chunk (thousands of keypoint percepts, ~100 chunks).
std::vector<size_t> vocabulary_positions(const std::vector<std::string>& blob_percepts,
                                         const std::vector<std::string>& percepts) {
  constexpr size_t kNone = std::numeric_limits<size_t>::max();
  std::unordered_map<std::string_view, size_t> at;
  for (const auto& p : blob_percepts) at.emplace(p, kNone);
  size_t found = 0;
  for (size_t i = 0; i < percepts.size() && found < at.size(); ++i)
    if (const auto it = at.find(percepts[i]); it != at.end() && it->second == kNone) it->second = i, ++found;
  std::vector<size_t> out;
  out.reserve(blob_percepts.size());
  for (const auto& p : blob_percepts) {
    const size_t i = at.at(p);
    util::require(i != kNone, "percept '" + p + "'", "not in the vocabulary");
    out.push_back(i);
  }
  return out;
}

}  // namespace

std::vector<double> presence_vector(const std::vector<std::string>& blob_percepts,
                                    const std::vector<std::string>& percepts) {
  std::vector<double> x(percepts.size(), 0.0);
  for (size_t i : vocabulary_positions(blob_percepts, percepts)) x[i] = 1.0;
  return x;
}

std::vector<double> area_vector(const std::vector<std::string>& blob_percepts, const std::vector<double>& blob_areas,
                                const std::vector<std::string>& percepts) {
  util::require(blob_areas.size() == blob_percepts.size(), "area_vector",
                std::to_string(blob_areas.size()) + " areas for " + std::to_string(blob_percepts.size()) + " chunks");
  std::vector<double> x(percepts.size(), 0.0);
  const std::vector<size_t> at = vocabulary_positions(blob_percepts, percepts);
  for (size_t k = 0; k < blob_percepts.size(); ++k) {
    util::require(std::isfinite(blob_areas[k]) && blob_areas[k] >= 0.0, "area_vector", "an area is negative or not finite");
    x[at[k]] += blob_areas[k];
  }
  return x;
}

void check_input(const std::string& input, const std::string& where) {
  util::require(input == "presence" || input == "area" || input == "tfidf", where,
                "must be presence, area or tfidf, not '" + input + "'");
}

std::vector<double> input_vector(const wm::VotingImage& image, const std::vector<std::string>& percepts,
                                 const std::string& input, const std::vector<double>& idf) {
  check_input(input, "baseline input");
  if (input == "presence") return presence_vector(image.percepts, percepts);
  std::vector<double> x = area_vector(image.percepts, image.areas, percepts);
  if (input == "area") return x;
  util::require(idf.size() == percepts.size(), "tfidf input",
                std::to_string(idf.size()) + " idf weights for " + std::to_string(percepts.size()) + " percepts");
  double norm = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    util::require(std::isfinite(idf[i]) && idf[i] >= 0.0, "tfidf input", "an idf weight is negative or not finite");
    x[i] *= idf[i];
    norm += x[i] * x[i];
  }
  if (norm > 0.0)
    for (double& v : x) v /= std::sqrt(norm);
  return x;
}

void PerceptronOptions::Check() const {
  util::require(std::isfinite(alpha) && alpha > 0, "perceptron.alpha", "must be > 0");
  util::require(std::isfinite(init_spread) && init_spread >= 0, "perceptron.init_spread",
                "must be >= 0");
}
void SvmOptions::Check() const {
  util::require(std::isfinite(c) && c > 0, "svm.c", "must be > 0");
  util::require(coordinates == "auto" || coordinates == "percepts" || coordinates == "span", "svm.coordinates",
                "must be auto, percepts or span, not '" + coordinates + "'");
}

Perceptron::Perceptron(const std::vector<std::string>& percepts, const PerceptronOptions& o)
    : percepts_(percepts), opt_(o) {
  o.Check();
  util::Rng rng(o.seed);
  for (size_t i = 0; i < percepts.size(); ++i) w_.push_back(rng.uniform(-1, 1) * o.init_spread);
  bias_ = rng.uniform(-1, 1) * o.init_spread;
}
double Perceptron::net(const std::vector<double>& x) const {
  check_x(x, w_.size(), "perceptron input");
  double n = bias_;
  for (size_t i = 0; i < x.size(); ++i) n += w_[i] * x[i];
  return n;
}
double Perceptron::output(const std::vector<double>& x) const { return 1.0 / (1.0 + std::exp(-net(x))); }
void Perceptron::train(const std::vector<double>& x, bool label, double step_scale) {
  util::require(std::isfinite(step_scale) && step_scale > 0.0, "perceptron training", "the step scale must be > 0");
  const double step = opt_.alpha * step_scale * ((label ? 1.0 : 0.0) - output(x));
  for (size_t i = 0; i < x.size(); ++i) w_[i] += step * x[i];
  bias_ += step;
}
Perceptron Perceptron::from_stored(double alpha, const std::vector<std::string>& percepts,
                                   std::vector<double> weights, const std::vector<double>& bias,
                                   const std::string& where) {
  PerceptronOptions o;
  o.alpha = alpha;
  try { o.Check(); } catch (const util::InputError& e) { throw util::InputError(where + ": " + e.what()); }
  require_finite_n(weights, percepts.size(), "weights", where);
  require_finite_n(bias, 1, "bias", where);
  Perceptron p(percepts, o);
  p.w_ = std::move(weights);
  p.bias_ = bias[0];
  return p;
}

LinearSvm::LinearSvm(const std::vector<std::string>& percepts, const SvmOptions& o)
    : percepts_(percepts), opt_(o), w_(percepts.size(), 0.0) {
  o.Check();
}
void LinearSvm::train(const std::vector<std::vector<double>>& xs, const std::vector<bool>& labels) {
  std::vector<size_t> order(xs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  train(xs, order, labels);
}

namespace {
// OpenCV's C-SVC with a linear kernel on the rows of `data` (one per training trial): w (in the
// columns of data) and b, with "> 0" aligned to the class predict() calls target.
std::pair<std::vector<double>, double> solve_linear_svc(const cv::Mat& data, const cv::Mat& resp, double c) {
  auto svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cv::ml::SVM::LINEAR);
  svm->setC(c);
  svm->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 10000, 1e-7));
  if (!svm->train(data, cv::ml::ROW_SAMPLE, resp)) throw util::Error("svm training: OpenCV failed");
  const cv::Mat sv = svm->getSupportVectors();  // linear: one compressed vector
  cv::Mat alpha, idx;
  const double rho = svm->getDecisionFunction(0, alpha, idx);
  std::vector<double> w(size_t(data.cols));
  for (int j = 0; j < data.cols; ++j) w[size_t(j)] = sv.at<float>(0, j) * alpha.at<double>(0);
  double b = -rho;
  // OpenCV's sign convention: align "> 0" with the class predict() calls target.
  int agree = 0;
  for (int i = 0; i < data.rows; ++i) {
    double d = b;
    for (int j = 0; j < data.cols; ++j) d += w[size_t(j)] * data.at<float>(i, j);
    const float p = svm->predict(data.row(i));
    agree += ((d > 0) == (p > 0.5f)) ? 1 : -1;
  }
  if (agree < 0) {
    for (auto& v : w) v = -v;
    b = -b;
  }
  return {std::move(w), b};
}
}  // namespace

void LinearSvm::train(const std::vector<std::vector<double>>& xs, const std::vector<size_t>& order,
                      const std::vector<bool>& labels) {
  util::require(order.size() == labels.size() && !order.empty(), "svm training", "needs vectors and labels");
  bool pos = false, neg = false;
  for (bool l : labels) (l ? pos : neg) = true;
  util::require(pos && neg, "svm training", "needs both target and non-target images");
  const size_t k = percepts_.size();
  // The vectors the trials use, each once (checked once).
  std::vector<size_t> used(order);
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  util::require(used.back() < xs.size(), "svm training", "a trial names no vector");
  for (size_t i : used) check_x(xs[i], k, "svm input");
  cv::Mat resp(static_cast<int>(order.size()), 1, CV_32S);
  for (size_t t = 0; t < order.size(); ++t) resp.at<int>(int(t)) = labels[t] ? 1 : 0;
  const bool span = opt_.coordinates == "span" || (opt_.coordinates == "auto" && used.size() < k);
  if (!span) {
    cv::Mat data(static_cast<int>(order.size()), static_cast<int>(k), CV_32F);
    for (size_t t = 0; t < order.size(); ++t)
      for (size_t j = 0; j < k; ++j) data.at<float>(int(t), int(j)) = static_cast<float>(xs[order[t]][j]);
    std::tie(w_, b_) = solve_linear_svc(data, resp, opt_.c);
    return;
  }
  // The same problem in the span of the vectors: the linear kernel depends only on their dot
  // products, G = X X^T = V L V^T, and the rows of Z = V L^(1/2) have those dot products. The
  // solver's w_z in those coordinates is w = X^T V L^(-1/2) w_z in the percepts' (docs/performance.md, "The SVM in the span").
  const size_t n = used.size();  // by their nonzero entries
  std::vector<std::vector<std::pair<uint32_t, double>>> nz(n);
  for (size_t a = 0; a < n; ++a)
    for (size_t j = 0; j < k; ++j)
      if (xs[used[a]][j] != 0.0) nz[a].emplace_back(uint32_t(j), xs[used[a]][j]);
  cv::Mat g(static_cast<int>(n), static_cast<int>(n), CV_64F);
  std::vector<double> dense(k, 0.0);
  for (size_t a = 0; a < n; ++a) {
    for (const auto& [j, v] : nz[a]) dense[j] = v;
    for (size_t bb = a; bb < n; ++bb) {
      double d = 0.0;
      for (const auto& [j, v] : nz[bb]) d += dense[j] * v;
      g.at<double>(int(a), int(bb)) = g.at<double>(int(bb), int(a)) = d;
    }
    for (const auto& [j, v] : nz[a]) dense[j] = 0.0;
  }
  cv::Mat lambda, vt;  // eigenvalues descending, eigenvectors as rows
  cv::eigen(g, lambda, vt);
  const double top = std::max(lambda.at<double>(0), 0.0);
  int r = 0;  // the rank: eigenvalues above rounding
  while (r < lambda.rows && lambda.at<double>(r) > top * 1e-10) ++r;
  if (r == 0) r = 1;  // every vector zero: any single coordinate (all zero) will do
  std::vector<size_t> row_of(xs.size(), 0);
  for (size_t a = 0; a < n; ++a) row_of[used[a]] = a;
  cv::Mat data(static_cast<int>(order.size()), r, CV_32F);
  for (size_t t = 0; t < order.size(); ++t)
    for (int e = 0; e < r; ++e)
      data.at<float>(int(t), e) = static_cast<float>(vt.at<double>(e, int(row_of[order[t]])) *
                                                     std::sqrt(std::max(lambda.at<double>(e), 0.0)));
  auto [wz, b] = solve_linear_svc(data, resp, opt_.c);
  std::vector<double> coef(n, 0.0);  // c = V L^(-1/2) w_z
  for (int e = 0; e < r; ++e) {
    const double l = lambda.at<double>(e);
    if (l <= 0.0) continue;
    const double s = wz[size_t(e)] / std::sqrt(l);
    for (size_t a = 0; a < n; ++a) coef[a] += vt.at<double>(e, int(a)) * s;
  }
  std::fill(w_.begin(), w_.end(), 0.0);
  for (size_t a = 0; a < n; ++a)
    for (const auto& [j, v] : nz[a]) w_[j] += coef[a] * v;
  b_ = b;
}

double LinearSvm::decision(const std::vector<double>& x) const {
  check_x(x, w_.size(), "svm input");
  double d = b_;
  for (size_t i = 0; i < x.size(); ++i) d += w_[i] * x[i];
  return d;
}
LinearSvm LinearSvm::from_stored(double c, const std::vector<std::string>& percepts,
                                 std::vector<double> weights, const std::vector<double>& bias,
                                 const std::string& where) {
  SvmOptions o;
  o.c = c;
  try { o.Check(); } catch (const util::InputError& e) { throw util::InputError(where + ": " + e.what()); }
  require_finite_n(weights, percepts.size(), "weights", where);
  require_finite_n(bias, 1, "bias", where);
  LinearSvm s(percepts, o);
  s.w_ = std::move(weights);
  s.b_ = bias[0];
  return s;
}

double balanced_threshold(const std::vector<double>& scores, const std::vector<bool>& labels, double preferred) {
  util::require(scores.size() == labels.size(), "balanced threshold", "needs one label a score");
  std::vector<std::pair<double, bool>> v;
  size_t pos = 0;
  for (size_t i = 0; i < scores.size(); ++i) {
    util::require(std::isfinite(scores[i]), "balanced threshold", "a score is not finite");
    v.emplace_back(scores[i], labels[i]);
    pos += labels[i];
  }
  const size_t neg = v.size() - pos;
  util::require(pos > 0 && neg > 0, "balanced threshold", "needs both classes");
  std::sort(v.begin(), v.end());
  // Below every score: all called positive. Walking up, each passed score turns negative; on the
  // interval between two neighbouring scores the threshold is `preferred` when it lies there,
  // else the midpoint.
  double best_t = 0, best_acc = -1;
  size_t fn = 0, tn = 0;  // scores <= t
  auto consider = [&](double lo, double hi) {
    const double t = preferred > lo && preferred < hi ? preferred : 0.5 * (lo + hi);
    const double acc = 0.5 * (double(pos - fn) / double(pos) + double(tn) / double(neg));
    if (acc > best_acc + 1e-12 || (std::abs(acc - best_acc) <= 1e-12 && std::abs(t - preferred) < std::abs(best_t - preferred))) {
      best_acc = acc;
      best_t = t;
    }
  };
  if (v.empty()) return preferred;  // (the require above already refused it)
  const double span = 1.0 + v.back().first - v.front().first;
  consider(v.front().first - span, v.front().first);
  for (size_t i = 0; i < v.size();) {
    size_t j = i;
    for (; j < v.size() && v[j].first == v[i].first; ++j) (v[j].second ? fn : tn) += 1;
    consider(v[i].first, j < v.size() ? v[j].first : v.back().first + span);
    i = j;
  }
  return best_t;
}

BaselineResult run_perceptron_experiment(const std::vector<wm::VotingImage>& images,
                                         const wm::VotingOptions& options,
                                         const PerceptronOptions& po) {
  const auto sched = wm::voting_schedule(images, options);
  const auto v = vocab(options, images);
  Perceptron p(v, po);
  BaselineResult r;
  for (size_t i : sched.train) {
    const auto x = presence_vector(images[i].percepts, v);
    r.train_correct.push_back(p.predict(x) == images[i].target);
    p.train(x, images[i].target);
  }
  for (size_t i : sched.test) {
    const auto x = presence_vector(images[i].percepts, v);
    r.test_correct.push_back(p.predict(x) == images[i].target);
    if (options.learn_during_test) p.train(x, images[i].target);
  }
  r.train_curve = wm::sliding_mean(r.train_correct, options.window);
  for (auto c : r.train_correct) r.train_total += c;
  for (auto c : r.test_correct) r.test_total += c;
  return r;
}

BaselineResult run_svm_experiment(const std::vector<wm::VotingImage>& images,
                                  const wm::VotingOptions& options, const SvmOptions& so) {
  const auto sched = wm::voting_schedule(images, options);
  const auto v = vocab(options, images);
  LinearSvm s(v, so);
  std::vector<std::vector<double>> xs;
  std::vector<bool> ls;
  for (size_t i : sched.train) {
    xs.push_back(presence_vector(images[i].percepts, v));
    ls.push_back(images[i].target);
  }
  s.train(xs, ls);
  BaselineResult r;
  for (size_t t = 0; t < xs.size(); ++t) r.train_correct.push_back(s.predict(xs[t]) == ls[t]);
  for (size_t i : sched.test)
    r.test_correct.push_back(s.predict(presence_vector(images[i].percepts, v)) == images[i].target);
  r.train_curve = wm::sliding_mean(r.train_correct, options.window);
  for (auto c : r.train_correct) r.train_total += c;
  for (auto c : r.test_correct) r.test_total += c;
  return r;
}

}  // namespace wmscene::baselines
