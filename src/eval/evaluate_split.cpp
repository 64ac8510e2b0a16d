// One split of an evaluation: its frames perceived by the split's model, the landmark percept,
// the classifiers and the peers trained on its training frames and their decisions on its test
// frames, all added to the run's tally.
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "eval/evaluate_internal.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"

namespace wmscene::eval {

namespace detail {

namespace {

// The WM's score: selected _L chunks minus selected _NL chunks (> 0 is a target vote).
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

}  // namespace

Tally::Tally(const EvaluateOptions& o, size_t scored_frames, bool learn) {
  const size_t N = scored_frames, T = o.targets.size();
  for (int w : o.wm_sizes) classifier_names.push_back("wm" + std::to_string(w));
  classifier_names.push_back("perceptron");
  classifier_names.push_back("svm");
  frozen.resize(T), online.resize(T), peers.resize(T);
  for (size_t t = 0; t < T; ++t) {
    for (const auto& n : classifier_names) {
      const int seeds = n.rfind("wm", 0) == 0 ? o.wm_seeds : 1;
      frozen[t][n] = Accumulator(seeds, N);
      if (learn) online[t][n] = Accumulator(seeds, N);
    }
    for (const auto& p : o.peers) peers[t][p] = Accumulator(1, N);
  }
  chunks_per_frame.assign(N, 0), labels_ms.assign(N, 0), blobs_ms.assign(N, 0), features_ms.assign(N, 0);
  vote_ms.assign(o.wm_sizes.size(), std::vector<double>(N, 0));
  landmarks.resize(T);
}

PerceivedFrames perceive_split(const Frames& frames, const pipeline::FeatureCorpus& corpus, const model::Model& m,
                               const pipeline::Perceiver& perceiver, const Split& sp, Tally& tally,
                               uint32_t model_key) {
  const bool masks = !tally.mask_files.empty();
  std::vector<size_t> corpus_of_frame;  // the model's training frames in the corpus (window_nn)
  for (const auto& f : m.provenance.files) {
    const auto it = frames.corpus_of.find(path_key(f));
    corpus_of_frame.push_back(it == frames.corpus_of.end() ? kNoFrame : it->second);
  }
  PerceivedFrames seen;
  auto perceive = [&](size_t c) -> const Perceived& {
    auto it = seen.find(c);
    if (it != seen.end()) return it->second;
    const pipeline::Perception p = perceiver.perceive_features(corpus.frames[c], frames.files[c]);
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
    if (masks) {
      q.labels = p.labels.labels;
      q.grid = p.grid;
      q.points = p.points;
    }
    return seen.emplace(c, std::move(q)).first->second;
  };
  for (size_t j : sp.train) perceive(frames.train[j].corpus);
  for (size_t k : sp.test) {
    const Perceived& q = perceive(frames.test[k].corpus);
    tally.chunks_per_frame[k] = double(q.chunks.size());
    tally.labels_ms[k] = q.labels_ms;
    tally.blobs_ms[k] = q.blobs_ms;
    tally.features_ms[k] = corpus.extract_ms[frames.test[k].corpus];
    tally.windows += q.windows;
    tally.unassigned += q.unassigned;
    if (masks) {
      // The units' classes from the frame's mask (checked before the run: readable, 8-bit, the
      // frame's size): an instrument beside the decisions, which never read it.
      util::Stopwatch clock;
      const cv::Mat mask = read_mask(tally.mask_files[k]);
      const std::vector<UnitTruth> truth = m.params.keypoint_units() ? point_truth(mask, q.points) : window_truth(mask, q.grid);
      if (truth.size() != q.labels.size())
        throw util::Error("evaluate: " + std::to_string(truth.size()) + " unit classes for " +
                          std::to_string(q.labels.size()) + " units of " + frames.files[frames.test[k].corpus]);
      for (size_t u = 0; u < truth.size(); ++u)
        tally.mask_units.push_back({model_key, q.labels[u], truth[u].cls});
      tally.mask_seconds += clock.seconds();
    }
  }
  return seen;
}

void add_landmarks(const Frames& frames, const Split& sp, const PerceivedFrames& seen, Tally& tally) {
  const size_t T = tally.landmarks.size();
  for (size_t t = 0; t < T; ++t) {
    std::vector<std::vector<std::string>> train_chunks;
    std::vector<bool> train_target;
    for (size_t j : sp.train) {
      train_chunks.push_back(seen.at(frames.train[j].corpus).chunks);
      train_target.push_back(frames.train[j].label[t]);
    }
    double a = 0, b = 0;
    LandmarkPercept& lm = tally.landmarks[t];
    lm.names.push_back(landmark_percept(train_chunks, train_target, &a, &b));
    lm.train_target += a, lm.train_other += b;
    for (size_t k : sp.test) {
      const auto& ch = seen.at(frames.test[k].corpus).chunks;
      const bool with = !lm.names.back().empty() && std::find(ch.begin(), ch.end(), lm.names.back()) != ch.end();
      if (frames.test[k].label[t]) ++lm.test_targets, lm.test_targets_with += with;
      else ++lm.test_others, lm.test_others_with += with;
    }
  }
}

void score_classifiers(const EvaluateOptions& o, bool learn, const Frames& frames, const Split& sp,
                       const PerceivedFrames& seen, const std::vector<std::string>& vocab,
                       const std::vector<double>& idf, Tally& tally) {
  const size_t T = o.targets.size();
  for (size_t t = 0; t < T; ++t) {
    std::vector<wm::VotingImage> imgs;
    for (size_t j : sp.train) {
      const Perceived& q = seen.at(frames.train[j].corpus);
      imgs.push_back({q.chunks, frames.train[j].label[t], q.areas});
    }
    pipeline::ClassifierOptions co = o.classifier;
    co.target_column = o.targets[t];
    co.train_trials = pipeline::train_trials_for(co.train_trials, imgs);  // auto: every training image
    for (size_t wi = 0; wi < o.wm_sizes.size(); ++wi) {
      co.wm_size = o.wm_sizes[wi];
      const std::string name = tally.classifier_names[wi];
      for (int s = 0; s < o.wm_seeds; ++s) {
        const uint64_t seed = o.build.seed + uint64_t(s);
        pipeline::VotingClassifiers c = pipeline::train_voting_classifiers(vocab, imgs, co, seed, idf);
        if (wi == 0 && s == 0) {
          // The baselines: deterministic, trained once on the first schedule.
          baselines::Perceptron pl = c.perceptron;
          // The online steps' class balance (EvaluateOptions::online_perceptron): the training
          // images' share of targets, in (0, 1) since training needs both classes.
          const bool balanced = o.online_perceptron == "balanced";
          const double pos_share = double(std::count_if(imgs.begin(), imgs.end(), [](const auto& im) { return im.target; })) /
                                   double(imgs.size());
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
            const Perceived& q = seen.at(frames.test[k].corpus);
            const auto x = baselines::input_vector({q.chunks, false, q.areas}, vocab, co.baseline_input, idf);
            const bool truth = frames.test[k].label[t];
            auto& fp = tally.frozen[t]["perceptron"];
            fp.values[0][k] = c.perceptron.output(x);
            fp.decisions[0][k] = c.perceptron.predict(x);
            auto& fs_ = tally.frozen[t]["svm"];
            fs_.values[0][k] = c.svm.decision(x);
            fs_.decisions[0][k] = c.svm.predict(x);
            if (learn) {
              auto& lp = tally.online[t]["perceptron"];
              lp.values[0][k] = pl.output(x);
              lp.decisions[0][k] = pl.predict(x);
              pl.train(x, truth, balanced ? 0.5 / (truth ? pos_share : 1.0 - pos_share) : 1.0);
              auto& ls = tally.online[t]["svm"];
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
          const wm::Vote v = frozen_voter.vote(seen.at(frames.test[k].corpus).chunks,
                                                  seen.at(frames.test[k].corpus).areas);
          if (s == 0 && t == 0) tally.vote_ms[wi][k] = vclock.ms();
          tally.frozen[t][name].decisions[size_t(s)][k] = v.target;
          tally.frozen[t][name].values[size_t(s)][k] = v.score();
        }
        if (learn) {
          wm::Voter lv = c.voter;
          for (size_t k : sp.test) {
            const wm::Vote v = lv.vote(seen.at(frames.test[k].corpus).chunks, seen.at(frames.test[k].corpus).areas);
            tally.online[t][name].decisions[size_t(s)][k] = v.target;
            tally.online[t][name].values[size_t(s)][k] = v.score();
            lv.feedback(frames.test[k].label[t]);
          }
          lv.flush();
        }
      }
    }
  }
}

void score_peers(const EvaluateOptions& o, const Frames& frames, const Split& sp, const PerceivedFrames& seen,
                 const std::map<size_t, FrameDescriptors>& desc, Tally& tally) {
  const size_t T = o.targets.size();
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
        d.tokens = seen.at(frames.train[j].corpus).tokens;
        token_desc.push_back(std::move(d));
      }
      for (const auto& d : token_desc) tr.push_back(&d);
    } else {
      for (size_t j : sp.train) tr.push_back(&desc.at(frames.train[j].corpus));
    }
    peer->train(tr);
    std::map<size_t, int> position;  // window_nn: corpus index -> position in the split's training list
    for (size_t j = 0; j < sp.train.size(); ++j) position[frames.train[sp.train[j]].corpus] = static_cast<int>(j);
    for (size_t k : sp.test) {
      std::vector<double> sim;
      if (pname == "percepts_tfidf") {
        FrameDescriptors q;
        q.tokens = seen.at(frames.test[k].corpus).tokens;
        sim = peer->similarities(q);
      } else if (pname == "window_nn") {
        FrameDescriptors q;
        for (size_t f : seen.at(frames.test[k].corpus).nearest_frames) {
          const auto it = position.find(f);
          q.votes.push_back(it == position.end() ? -1 : it->second);
        }
        sim = peer->similarities(q);
      } else {
        sim = peer->similarities(desc.at(frames.test[k].corpus));
      }
      const size_t best = size_t(std::max_element(sim.begin(), sim.end()) - sim.begin());
      for (size_t t = 0; t < T; ++t) {
        std::vector<bool> tt;
        for (size_t j : sp.train) tt.push_back(frames.train[j].label[t]);
        auto& a = tally.peers[t][pname];
        a.decisions[0][k] = tt[best];
        a.values[0][k] = peer_value(sim, tt);
      }
    }
  }
}

}  // namespace detail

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

}  // namespace wmscene::eval
