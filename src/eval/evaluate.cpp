#include "eval/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <sstream>

#include "io/image.hpp"
#include "io/labels.hpp"
#include "model/model.hpp"
#include "pipeline/perceiver.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/progress.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::eval {

namespace fs = std::filesystem;
using util::InputError;

void EvaluateOptions::Check() const {
  baselines::check_input(classifier.baseline_input, "--baseline-input");
  if (leave_one_out) {
    util::require(!labels.empty(), "--labels", "is required with --leave-one-out");
    util::require(folds == 0 || folds >= 2, "--folds", "must be 2 or more (0: one fold per frame)");
    util::require(train.empty() && train_labels.empty() && test.empty() && test_labels.empty(), "--leave-one-out",
                  "takes --images and --labels, not --train / --test");
  } else {
    util::require(!train_labels.empty(), "--train-labels", "is required (or --leave-one-out)");
    util::require(!test_labels.empty(), "--test-labels", "is required (or --leave-one-out)");
    util::require(images.empty() && labels.empty(), "--images / --labels", "belong to --leave-one-out");
    util::require(!percepts_all, "--percepts", "'all' belongs to --leave-one-out");
    util::require(folds == 0, "--folds", "belongs to --leave-one-out");
  }
  util::require(!targets.empty(), "--target", "is required: one or more label columns");
  std::set<std::string> seen;
  for (const auto& t : targets) {
    util::require(!t.empty(), "--target", "holds an empty column name");
    util::require(t != "margin" && t != "file", "--target", "'" + t + "' is not a place column");
    util::require(seen.insert(t).second, "--target", "names '" + t + "' twice");
  }
  util::require(!wm_sizes.empty(), "--wm-sizes", "must list one or more capacities");
  for (int w : wm_sizes) util::require(w >= 1 && w <= 6, "--wm-sizes", "each capacity must be in 1..6");
  util::require(wm_seeds >= 1 && wm_seeds <= 50, "--wm-seeds", "must be in 1..50");
  for (const auto& p : peers) {
    const auto& names = peer_names();
    util::require(std::find(names.begin(), names.end(), p) != names.end(), "--peers", "unknown peer '" + p + "'");
  }
  peer.Check();
  build.params.Check();
  build.cluster.Check();
  build.tree.Check();
  build.CheckMst();
  pipeline::ClassifierOptions c = classifier;
  c.labels_csv = "-";
  c.target_column = "-";
  c.wm_size = wm_sizes.front();
  c.Check();
  build.perceive.Check();
  features::DeviceSpec::parse(build.device);
}

namespace {

std::string path_key(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(path, ec);
  return ec ? fs::path(path).lexically_normal().string() : p.string();
}

// A label CSV with its margin column and the target columns checked.
struct LabelSet {
  io::LabelTable table;
  std::vector<std::vector<int>> columns;  // per target, per row
  std::vector<int> margin;                // per row
};

LabelSet read_label_set(const std::string& csv, const std::string& option, const std::vector<std::string>& targets) {
  if (!fs::exists(csv)) throw InputError(option + ": '" + csv + "' does not exist");
  LabelSet s;
  s.table = io::read_labels(csv, true);
  for (const auto& t : targets) {
    if (s.table.column_index(t) < 0) throw InputError(option + ": " + csv + " has no column '" + t + "'");
    s.columns.push_back(s.table.binary_column(t));
  }
  s.margin = s.table.column_index("margin") >= 0 ? s.table.binary_column("margin")
                                                  : std::vector<int>(s.table.paths.size(), 0);
  return s;
}

// A frame with labels: its corpus index and one 0/1 label per target.
struct Labelled {
  size_t corpus = 0;
  std::vector<bool> label;
};

// Frames of a protocol step: percepts learned from percept_frames (corpus indices), the
// classifiers and peers trained on train, test scored (indices into the labelled lists).
struct Split {
  std::vector<size_t> percept_frames;
  std::vector<size_t> train, test;
};

constexpr size_t kNoFrame = static_cast<size_t>(-1);

// A frame as one model perceives it.
struct Perceived {
  std::vector<std::string> chunks;  // percept name per chunk
  std::vector<double> areas;        // per chunk: its share of the frame's windows
  std::vector<int> tokens;          // percept id per assigned window
  std::vector<size_t> nearest_frames;  // per window: corpus index of its nearest row's frame (kNoFrame: none)
  size_t windows = 0, unassigned = 0;
  double labels_ms = 0, blobs_ms = 0;
};

// Per method: decisions and scores per seed and scored frame.
struct Accumulator {
  std::vector<std::vector<bool>> decisions;
  std::vector<std::vector<double>> values;
  Accumulator() = default;
  Accumulator(int seeds, size_t frames)
      : decisions(size_t(seeds), std::vector<bool>(frames, false)), values(size_t(seeds), std::vector<double>(frames, 0)) {}
};

double mean_defined(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v)
    if (!std::isnan(x)) s += x, ++n;
  return n ? s / n : NAN;
}

MethodResult finish(const std::string& name, const Accumulator& a, const std::vector<bool>& truth) {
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

void check_stop() {
  if (util::stop_requested()) throw util::Error("interrupted; no result was written");
}

// The WM's score: selected _L chunks minus selected _NL chunks (> 0 is a target vote).
double vote_value(const wm::Vote& v) { return double(v.landmark - v.non_landmark); }

// The peers' score: the best similarity among target training frames minus the best among the
// others (> 0 when the best training frame is a target, up to ties).
double peer_value(const std::vector<double>& sim, const std::vector<bool>& train_truth) {
  double best_t = -INFINITY, best_o = -INFINITY;
  for (size_t j = 0; j < sim.size(); ++j) {
    double& best = train_truth[j] ? best_t : best_o;
    best = std::max(best, sim[j]);
  }
  return best_t - best_o;
}

std::string fmt(const char* f, double v) {
  if (std::isnan(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

nlohmann::json num(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

}  // namespace

EvaluationResult evaluate(const EvaluateOptions& o) {
  o.Check();
  util::Stopwatch total, stage;
  EvaluationResult res;
  auto end_stage = [&](const std::string& name) {
    res.stages.push_back({name, stage.seconds()});
    util::log().info("evaluate: {} {:.1f} s", name, stage.seconds());
    stage.restart();
  };

  // ---- inputs, all checked before the long work ----
  std::optional<model::Model> loaded;
  if (!o.model.empty()) loaded.emplace(model::load_model(o.model));
  const features::FeatureParams params = loaded ? loaded->params : o.build.params;

  std::vector<std::string> files;              // the corpus, in order
  std::map<std::string, size_t> corpus_of;     // path key -> corpus index
  auto add_file = [&](const std::string& f) {
    const auto [it, added] = corpus_of.emplace(path_key(f), files.size());
    if (added) files.push_back(f);
    return it->second;
  };
  std::vector<Labelled> train_frames, test_frames;
  std::vector<size_t> percept_frames;
  const size_t T = o.targets.size();
  auto labelled_rows = [&](const LabelSet& s, std::vector<Labelled>& out, std::vector<std::string>* margin_files,
                           std::vector<std::string>* scored_files, const std::set<std::string>* allowed,
                           const std::string& images_option) {
    for (size_t r = 0; r < s.table.paths.size(); ++r) {
      if (allowed && !allowed->count(path_key(s.table.paths[r])))
        throw InputError(s.table.csv_path + ": '" + s.table.files[r] + "' is not among the images of " + images_option);
      if (s.margin[r]) {
        if (margin_files) margin_files->push_back(s.table.files[r]);
        continue;
      }
      Labelled l;
      l.corpus = add_file(s.table.paths[r]);
      for (size_t t = 0; t < T; ++t) l.label.push_back(s.columns[t][r] == 1);
      out.push_back(l);
      if (scored_files) scored_files->push_back(s.table.files[r]);
    }
  };
  if (o.leave_one_out) {
    const LabelSet ls = read_label_set(o.labels, "--labels", o.targets);
    std::set<std::string> allowed;
    if (!o.images.empty()) {
      for (const auto& f : pipeline::resolve_images(o.images)) {
        allowed.insert(path_key(f));
        percept_frames.push_back(add_file(f));
      }
    }
    labelled_rows(ls, test_frames, &res.margin_files, &res.scored_files, o.images.empty() ? nullptr : &allowed, "--images");
    if (o.images.empty())
      for (const auto& p : ls.table.paths) percept_frames.push_back(add_file(p));
    train_frames = test_frames;
    if (test_frames.size() < 3) throw InputError("--labels: " + o.labels + " holds " + std::to_string(test_frames.size()) +
                                                 " scored frames (margin 0); leave-one-out needs 3 or more");
    res.protocol = o.folds > 0 && size_t(o.folds) < test_frames.size()
                       ? std::to_string(o.folds) + "-fold cross-validation (interleaved)"
                       : "leave-one-out";
    if (o.percepts_all || loaded) res.protocol += " (percepts from all frames)";
  } else {
    const LabelSet tr = read_label_set(o.train_labels, "--train-labels", o.targets);
    const LabelSet te = read_label_set(o.test_labels, "--test-labels", o.targets);
    if (!o.train.empty())
      for (const auto& f : pipeline::resolve_images(o.train)) percept_frames.push_back(add_file(f));
    labelled_rows(tr, train_frames, nullptr, nullptr, nullptr, "");
    if (o.train.empty())
      for (const auto& l : train_frames) percept_frames.push_back(l.corpus);
    std::set<std::string> allowed;
    if (!o.test.empty())
      for (const auto& f : pipeline::resolve_images(o.test)) allowed.insert(path_key(f));
    labelled_rows(te, test_frames, &res.margin_files, &res.scored_files, o.test.empty() ? nullptr : &allowed, "--test");
    if (test_frames.empty())
      throw InputError("--test-labels: " + o.test_labels + " holds no scored frame (no row, or every row has margin 1)");
    if (allowed.size() > te.table.paths.size())
      util::log().warn("evaluate: {} images of --test have no row in {}; not scored", allowed.size() - te.table.paths.size(),
                       o.test_labels);
    res.protocol = "two-pass";
  }
  // ---- splits ----
  std::vector<Split> splits;
  if (o.leave_one_out) {
    // Fold f holds out the scored frames i with i % K == f (K = frames: leave-one-out).
    const size_t K = o.folds > 0 ? std::min(size_t(o.folds), test_frames.size()) : test_frames.size();
    for (size_t f = 0; f < K; ++f) {
      Split s;
      std::set<size_t> held;
      for (size_t j = 0; j < test_frames.size(); ++j) {
        if (j % K == f) s.test.push_back(j), held.insert(test_frames[j].corpus);
        else s.train.push_back(j);
      }
      if (!(o.percepts_all || loaded))
        for (size_t c : percept_frames)
          if (!held.count(c)) s.percept_frames.push_back(c);
      splits.push_back(std::move(s));
    }
    if (o.percepts_all || loaded) splits.front().percept_frames = percept_frames;
  } else {
    Split s;
    s.percept_frames = percept_frames;
    for (size_t j = 0; j < train_frames.size(); ++j) s.train.push_back(j);
    for (size_t j = 0; j < test_frames.size(); ++j) s.test.push_back(j);
    splits.push_back(std::move(s));
  }
  // Every training set holds a target and another frame of every column.
  for (size_t t = 0; t < T; ++t)
    for (const auto& sp : splits) {
      size_t pos = 0;
      for (size_t j : sp.train) pos += train_frames[j].label[t];
      const size_t neg = sp.train.size() - pos;
      if (pos == 0 || neg == 0)
        throw InputError("--target " + o.targets[t] + ": " +
                         (o.leave_one_out ? "a fold's training frames hold " : "the training frames hold ") +
                         std::to_string(pos) + " targets and " + std::to_string(neg) +
                         " others (scored rows); one of each is needed");
    }

  // ---- features and peer descriptors, once ----
  check_stop();
  const pipeline::FeatureCorpus corpus =
      pipeline::extract_corpus(files, params, o.build.device, io::OnBadImage::Fail, false);
  end_stage("features (" + std::to_string(files.size()) + " frames on " + corpus.device + ")");
  std::vector<std::string> pixel_peers;
  for (const auto& p : o.peers)
    if (p != "percepts_tfidf" && p != "window_nn") pixel_peers.push_back(p);
  std::map<size_t, FrameDescriptors> desc;  // corpus index -> descriptors (labelled frames)
  if (!pixel_peers.empty()) {
    std::set<size_t> need;
    for (const auto& l : train_frames) need.insert(l.corpus);
    for (const auto& l : test_frames) need.insert(l.corpus);
    util::Progress progress("peer descriptors", need.size());
    for (size_t c : need) {
      check_stop();
      desc[c] = describe_frame(features::to_bgr8(io::load_image(files[c]), files[c]), o.peer);
      progress.step();
    }
    progress.done();
    end_stage("peer descriptors");
  }

  const bool shared_model = loaded || o.percepts_all || !o.leave_one_out;
  const bool learn = o.learn && !o.leave_one_out;
  if (o.learn && o.leave_one_out)
    res.notes.push_back("--learn: in leave-one-out each fold tests one frame, whose decision is made before its label "
                        "arrives, so online learning gives the frozen decisions; it was not run.");
  if (loaded) res.notes.push_back("Percepts of the model " + o.model + " (learned from its own training images; the "
                                  "classifiers were trained anew per target).");
  else if (o.leave_one_out && o.percepts_all)
    res.notes.push_back("--percepts all: the percepts were learned once, without labels, from every frame (the held-out "
                        "frame included); only the classifiers and peers leave the frame out.");

  // ---- accumulators ----
  const size_t N = test_frames.size();
  std::vector<std::string> classifier_names;
  for (int w : o.wm_sizes) classifier_names.push_back("wm" + std::to_string(w));
  classifier_names.push_back("perceptron");
  classifier_names.push_back("svm");
  std::vector<std::map<std::string, Accumulator>> frozen(T), online(T), peer_acc(T);
  for (size_t t = 0; t < T; ++t) {
    for (const auto& n : classifier_names) {
      const int seeds = n.rfind("wm", 0) == 0 ? o.wm_seeds : 1;
      frozen[t][n] = Accumulator(seeds, N);
      if (learn) online[t][n] = Accumulator(seeds, N);
    }
    for (const auto& p : o.peers) peer_acc[t][p] = Accumulator(1, N);
  }
  std::vector<double> chunks_per_frame(N), labels_ms(N), blobs_ms(N), features_ms(N);
  std::vector<std::vector<double>> vote_ms(o.wm_sizes.size(), std::vector<double>(N, 0));
  size_t windows = 0, unassigned = 0;
  double percept_s = 0, perceive_s = 0, classify_s = 0, peer_s = 0;
  std::vector<double> percept_counts;

  std::vector<LandmarkPercept> landmarks(T);

  // ---- the splits ----
  std::optional<model::Model> shared;
  if (loaded) shared = std::move(loaded);
  // Folds: one exact MST over every percept frame, computed once; each fold's exact MST is
  // grown around its edges between the fold's rows (pipeline::learn_percepts with a base). The
  // approximate tree (--mst approx, or auto above its size) is no such base: each fold builds its own.
  std::optional<pipeline::CorpusMst> base;
  pipeline::BuildOptions bo = o.build;
  bo.params = params;
  size_t percept_rows = 0;
  for (size_t i : percept_frames) percept_rows += corpus.frames[i].set.rows();
  if (!shared_model && o.build.core_k == 0 && !pipeline::uses_approx_mst(bo, percept_rows) &&
      !pipeline::pools_segments(params)) {
    util::Stopwatch clock;
    base = pipeline::corpus_mst(corpus, percept_frames, bo);
    percept_s += clock.seconds();
    res.notes.push_back("Each fold's exact MST was grown around the edges of the MST of all frames between the fold's "
                        "rows (they belong to the fold's MST by the cut property), which joins those pieces without a "
                        "scan.");
  }
  util::Progress progress(o.leave_one_out ? "folds" : "evaluate", splits.size());
  for (size_t si = 0; si < splits.size(); ++si) {
    check_stop();
    const Split& sp = splits[si];
    util::Stopwatch clock;
    std::optional<model::Model> fold_model;
    if (!shared || !shared_model) {
      model::Model m = pipeline::learn_percepts(corpus, sp.percept_frames, bo, nullptr, base ? &*base : nullptr);
      if (shared_model) shared = std::move(m);
      else fold_model = std::move(m);
    }
    const model::Model& m = fold_model ? *fold_model : *shared;
    if (si == 0) {
      res.percept_frames = m.provenance.files.size();
      res.percepts = m.percepts.size();
    }
    if (si == 0 || !shared_model) percept_counts.push_back(double(m.percepts.size()));
    percept_s += clock.seconds();
    clock.restart();

    // Perceive every frame the split needs.
    pipeline::PerceiveOptions po = o.build.perceive;
    po.device = "scalar";  // the features are extracted already; no device is started per split
    po.threads = o.build.threads;
    pipeline::Perceiver perceiver(m, po);
    std::vector<size_t> corpus_of_frame;  // the model's training frames in the corpus (window_nn)
    for (const auto& f : m.provenance.files) {
      const auto it = corpus_of.find(path_key(f));
      corpus_of_frame.push_back(it == corpus_of.end() ? kNoFrame : it->second);
    }
    std::map<size_t, Perceived> seen;
    auto perceive = [&](size_t c) -> const Perceived& {
      auto it = seen.find(c);
      if (it != seen.end()) return it->second;
      const pipeline::Perception p = perceiver.perceive_features(corpus.frames[c], files[c]);
      Perceived q;
      q.chunks = perceiver.chunk_percepts(p);
      q.areas = pipeline::Perceiver::chunk_areas(p);
      // One word per assigned window, as bag-of-words retrieval has one per descriptor: the
      // bag is the frame's percept histogram (its area per percept), IDF weighting the walls down.
      for (int l : p.labels.labels)
        if (l > 0) q.tokens.push_back(l);
      for (int64_t row : p.nearest)
        q.nearest_frames.push_back(row < 0 ? kNoFrame : corpus_of_frame[static_cast<size_t>(m.frame_of[static_cast<size_t>(row)])]);
      q.windows = p.labels.labels.size();
      for (int l : p.labels.labels) q.unassigned += l == 0;
      q.labels_ms = p.labels_ms;
      q.blobs_ms = p.blobs_ms;
      return seen.emplace(c, std::move(q)).first->second;
    };
    for (size_t j : sp.train) perceive(train_frames[j].corpus);
    for (size_t k : sp.test) {
      const Perceived& q = perceive(test_frames[k].corpus);
      chunks_per_frame[k] = double(q.chunks.size());
      labels_ms[k] = q.labels_ms;
      blobs_ms[k] = q.blobs_ms;
      features_ms[k] = corpus.extract_ms[test_frames[k].corpus];
      windows += q.windows;
      unassigned += q.unassigned;
    }
    perceive_s += clock.seconds();
    clock.restart();

    // The landmark percept of each target in this split (chosen on its training frames).
    for (size_t t = 0; t < T; ++t) {
      std::vector<std::vector<std::string>> train_chunks;
      std::vector<bool> train_target;
      for (size_t j : sp.train) {
        train_chunks.push_back(seen.at(train_frames[j].corpus).chunks);
        train_target.push_back(train_frames[j].label[t]);
      }
      double a = 0, b = 0;
      LandmarkPercept& lm = landmarks[t];
      lm.names.push_back(landmark_percept(train_chunks, train_target, &a, &b));
      lm.train_target += a, lm.train_other += b;
      for (size_t k : sp.test) {
        const auto& ch = seen.at(test_frames[k].corpus).chunks;
        const bool with = !lm.names.back().empty() && std::find(ch.begin(), ch.end(), lm.names.back()) != ch.end();
        if (test_frames[k].label[t]) ++lm.test_targets, lm.test_targets_with += with;
        else ++lm.test_others, lm.test_others_with += with;
      }
    }

    // Classifiers, per target.
    const std::vector<std::string> vocab = m.percept_names();
    const std::vector<double>& idf = perceiver.idf();
    for (size_t t = 0; t < T; ++t) {
      std::vector<wm::VotingImage> imgs;
      for (size_t j : sp.train) {
        const Perceived& q = seen.at(train_frames[j].corpus);
        imgs.push_back({q.chunks, train_frames[j].label[t], q.areas});
      }
      pipeline::ClassifierOptions co = o.classifier;
      co.target_column = o.targets[t];
      for (size_t wi = 0; wi < o.wm_sizes.size(); ++wi) {
        co.wm_size = o.wm_sizes[wi];
        const std::string name = classifier_names[wi];
        for (int s = 0; s < o.wm_seeds; ++s) {
          const uint64_t seed = o.build.seed + uint64_t(s);
          pipeline::VotingClassifiers c = pipeline::train_voting_classifiers(vocab, imgs, co, seed, idf);
          if (wi == 0 && s == 0) {
            // The baselines: deterministic, trained once on the first schedule.
            baselines::Perceptron pl = c.perceptron;
            std::vector<std::vector<double>> xs;
            std::vector<bool> ys;
            if (learn) {
              const auto sched = wm::voting_schedule(imgs, pipeline::voting_options(vocab, co, seed));
              for (size_t i : sched.train) {
                xs.push_back(baselines::input_vector(imgs[i], vocab, co.baseline_input, idf));
                ys.push_back(imgs[i].target);
              }
            }
            baselines::LinearSvm svm_l = c.svm;
            for (size_t k : sp.test) {
              const Perceived& q = seen.at(test_frames[k].corpus);
              const auto x = baselines::input_vector({q.chunks, false, q.areas}, vocab, co.baseline_input, idf);
              const bool truth = test_frames[k].label[t];
              auto& fp = frozen[t]["perceptron"];
              fp.values[0][k] = c.perceptron.output(x);
              fp.decisions[0][k] = c.perceptron.predict(x);
              auto& fs_ = frozen[t]["svm"];
              fs_.values[0][k] = c.svm.decision(x);
              fs_.decisions[0][k] = c.svm.predict(x);
              if (learn) {
                auto& lp = online[t]["perceptron"];
                lp.values[0][k] = pl.output(x);
                lp.decisions[0][k] = pl.predict(x);
                pl.train(x, truth);
                auto& ls = online[t]["svm"];
                ls.values[0][k] = svm_l.decision(x);
                ls.decisions[0][k] = svm_l.predict(x);
                xs.push_back(x);
                ys.push_back(truth);
                svm_l.train(xs, ys);
              }
            }
          }
          wm::Voter frozen_voter = c.voter;
          frozen_voter.set_learning(false);
          frozen_voter.wm().set_epsilon(0.0);
          for (size_t k : sp.test) {
            util::Stopwatch vclock;
            const wm::Vote v = frozen_voter.vote(seen.at(test_frames[k].corpus).chunks,
                                                    seen.at(test_frames[k].corpus).areas);
            if (s == 0 && t == 0) vote_ms[wi][k] = vclock.ms();
            frozen[t][name].decisions[size_t(s)][k] = v.target;
            frozen[t][name].values[size_t(s)][k] = vote_value(v);
          }
          if (learn) {
            wm::Voter lv = c.voter;
            for (size_t k : sp.test) {
              const wm::Vote v = lv.vote(seen.at(test_frames[k].corpus).chunks, seen.at(test_frames[k].corpus).areas);
              online[t][name].decisions[size_t(s)][k] = v.target;
              online[t][name].values[size_t(s)][k] = vote_value(v);
              lv.feedback(test_frames[k].label[t]);
            }
            lv.flush();
          }
        }
      }
    }
    classify_s += clock.seconds();
    clock.restart();

    // Peers: trained on the split's labelled training frames.
    for (const auto& pname : o.peers) {
      auto peer = make_peer(pname, o.peer);
      std::vector<FrameDescriptors> token_desc;  // percepts_tfidf: this model's percepts
      std::vector<const FrameDescriptors*> tr;
      if (pname == "window_nn") {
        token_desc.resize(sp.train.size());  // nothing to describe: the votes are the query's
        for (const auto& d : token_desc) tr.push_back(&d);
      } else if (pname == "percepts_tfidf") {
        token_desc.reserve(sp.train.size());
        for (size_t j : sp.train) {
          FrameDescriptors d;
          d.tokens = seen.at(train_frames[j].corpus).tokens;
          token_desc.push_back(std::move(d));
        }
        for (const auto& d : token_desc) tr.push_back(&d);
      } else {
        for (size_t j : sp.train) tr.push_back(&desc.at(train_frames[j].corpus));
      }
      peer->train(tr);
      std::map<size_t, int> position;  // window_nn: corpus index -> position in the split's training list
      for (size_t j = 0; j < sp.train.size(); ++j) position[train_frames[sp.train[j]].corpus] = static_cast<int>(j);
      for (size_t k : sp.test) {
        std::vector<double> sim;
        if (pname == "percepts_tfidf") {
          FrameDescriptors q;
          q.tokens = seen.at(test_frames[k].corpus).tokens;
          sim = peer->similarities(q);
        } else if (pname == "window_nn") {
          FrameDescriptors q;
          for (size_t f : seen.at(test_frames[k].corpus).nearest_frames) {
            const auto it = position.find(f);
            q.votes.push_back(it == position.end() ? -1 : it->second);
          }
          sim = peer->similarities(q);
        } else {
          sim = peer->similarities(desc.at(test_frames[k].corpus));
        }
        const size_t best = size_t(std::max_element(sim.begin(), sim.end()) - sim.begin());
        for (size_t t = 0; t < T; ++t) {
          std::vector<bool> tt;
          for (size_t j : sp.train) tt.push_back(train_frames[j].label[t]);
          auto& a = peer_acc[t][pname];
          a.decisions[0][k] = tt[best];
          a.values[0][k] = peer_value(sim, tt);
        }
      }
    }
    peer_s += clock.seconds();
    progress.step();
  }
  progress.done();
  res.stages.push_back({"percepts: MST, cut, search tree (" + std::to_string(percept_counts.size()) + " models)", percept_s});
  res.stages.push_back({"window labels and chunks", perceive_s});
  res.stages.push_back({"classifiers: training and decisions", classify_s});
  res.stages.push_back({"peers: training and retrieval", peer_s});
  res.models = percept_counts.size();
  res.percepts_mean = std::accumulate(percept_counts.begin(), percept_counts.end(), 0.0) / double(percept_counts.size());

  // ---- results ----
  res.unassigned = windows ? double(unassigned) / double(windows) : 0.0;
  res.chunks_median = util::median(chunks_per_frame);
  res.chunks_mean = std::accumulate(chunks_per_frame.begin(), chunks_per_frame.end(), 0.0) / double(N);
  res.features_ms = util::median(features_ms);
  res.labels_ms = util::median(labels_ms);
  res.blobs_ms = util::median(blobs_ms);
  for (const auto& v : vote_ms) res.vote_ms.push_back(util::median(v));
  res.ms_per_frame = res.features_ms + res.labels_ms + res.blobs_ms + *std::max_element(res.vote_ms.begin(), res.vote_ms.end());
  {
    std::ostringstream s;
    s << params.describe();
    if (!o.model.empty()) s << ", percepts of " << o.model;
    else {
      s << ", cut " << o.build.cluster.rule;
      if (o.build.cluster.rule == "condensed") {
        s << " min cluster size " << o.build.cluster.min_cluster_size << " join " << o.build.cluster.join;
        if (o.build.cluster.join == "gate") s << " unassigned " << o.build.cluster.unassigned;
        if (o.build.cluster.epsilon > 0) s << " epsilon " << o.build.cluster.epsilon;
      }
      else s << " K " << o.build.cluster.clusters;
      if (o.build.max_df < 1.0) s << ", max df " << o.build.max_df;
      if (o.build.core_k > 0) s << ", core k " << o.build.core_k;
      if (o.build.mst != "exact") s << ", mst " << o.build.mst << " k " << o.build.mst_k;
    }
    s << "; WM " << o.classifier.wm_mode << " alpha " << o.classifier.alpha << " epsilon " << o.classifier.epsilon << " init " << o.classifier.init_mean
      << " trials " << o.classifier.train_trials << (o.classifier.separate_start_unit ? " separate start unit" : "")
      << (o.classifier.wm_area_levels > 1 ? " area levels " + std::to_string(o.classifier.wm_area_levels) : "")
      ;
    if (!std::isnan(o.classifier.wm_test_prior)) s << " test prior " << o.classifier.wm_test_prior;
    if (o.classifier.wm_or_code != "none") s << " OR code " << o.classifier.wm_or_code;
    s << ", seeds " << o.wm_seeds << "; baselines on " << o.classifier.baseline_input;
    if (o.build.perceive.max_chunks > 0) s << ", max chunks " << o.build.perceive.max_chunks;
    if (o.build.perceive.blobs.merge_percepts) s << ", chunks percepts";
    if (o.build.perceive.blobs.min_blob_size > 1) s << ", min blob " << o.build.perceive.blobs.min_blob_size;
    res.settings = s.str();
  }
  for (size_t t = 0; t < T; ++t) {
    TargetResult tr;
    tr.column = o.targets[t];
    tr.landmark = landmarks[t];
    if (!splits.empty()) {
      tr.landmark.train_target /= double(splits.size());
      tr.landmark.train_other /= double(splits.size());
    }
    for (const auto& l : test_frames) tr.truth.push_back(l.label[t]);
    for (const auto& l : train_frames) (l.label[t] ? tr.train_targets : tr.train_others)++;
    for (const auto& n : classifier_names) {
      tr.classifiers.push_back(finish(n, frozen[t][n], tr.truth));
      if (learn) tr.learned.push_back(finish(n, online[t][n], tr.truth));
    }
    for (const auto& p : o.peers) tr.peers.push_back(finish(p, peer_acc[t][p], tr.truth));
    res.targets.push_back(std::move(tr));
  }
  res.seconds = total.seconds();
  return res;
}

std::string landmark_percept(const std::vector<std::vector<std::string>>& chunks, const std::vector<bool>& target,
                             double* target_rate, double* other_rate) {
  util::require(chunks.size() == target.size(), "landmark_percept", "one target flag per image");
  std::map<std::string, std::pair<size_t, size_t>> with;  // name -> (target images, other images) holding it
  size_t targets = 0, others = 0;
  for (size_t i = 0; i < chunks.size(); ++i) {
    (target[i] ? targets : others)++;
    for (const auto& n : std::set<std::string>(chunks[i].begin(), chunks[i].end()))
      (target[i] ? with[n].first : with[n].second)++;
  }
  // The gap c_t / targets - c_o / others compared exactly, as c_t * others - c_o * targets (with
  // an empty class counting as rate 0).
  const int64_t nt = static_cast<int64_t>(std::max<size_t>(targets, 1)), no = static_cast<int64_t>(std::max<size_t>(others, 1));
  std::string best;
  int64_t gap = std::numeric_limits<int64_t>::min();
  double a_best = 0, b_best = 0;
  for (const auto& [name, c] : with) {
    const int64_t g = static_cast<int64_t>(c.first) * no - static_cast<int64_t>(c.second) * nt;
    if (g > gap) {
      gap = g, best = name;
      a_best = targets ? double(c.first) / double(targets) : 0.0;
      b_best = others ? double(c.second) / double(others) : 0.0;
    }
  }
  if (target_rate) *target_rate = a_best;
  if (other_rate) *other_rate = b_best;
  return best;
}

// ---- output ----

namespace {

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

}  // namespace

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
  return j;
}

std::string EvaluationResult::table() const {
  std::ostringstream s;
  s << "evaluate: " << protocol << ", " << scored_files.size() << " scored frames";
  if (!margin_files.empty()) s << " (" << margin_files.size() << " margin frames not scored)";
  s << "\n  " << settings << "\n  percepts " << percepts;
  if (models > 1) s << " (mean " << fmt("%.1f", percepts_mean) << " over " << models << " models)";
  s << ", unassigned windows " << fmt("%.0f%%", 100 * unassigned) << ", chunks a frame median " << fmt("%.0f", chunks_median)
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
  return s.str();
}

}  // namespace wmscene::eval
