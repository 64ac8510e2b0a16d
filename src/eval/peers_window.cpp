// The peers on the model's windows, whose descriptors the caller fills from the model: the
// percepts_tfidf peer (bags of window percept ids) and the window_nn peer (each window's vote
// for the frame of its nearest database row).
#include <algorithm>

#include "eval/peers_internal.hpp"
#include "util/error.hpp"

namespace wmscene::eval::detail {

using util::require;

namespace {

// TF-IDF over FrameDescriptors::tokens, cosine similarity. The vocabulary is the ids seen in
// training (0 .. max id); a query id beyond it is in no training frame and so weighs 0.
class PerceptsTfidfPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "percepts_tfidf"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    int max_id = 0;
    std::vector<std::vector<int>> bags;
    for (size_t i = 0; i < frames.size(); ++i) {
      for (int t : frames[i]->tokens) {
        require(t >= 0, "percepts_tfidf peer: training frame " + std::to_string(i),
                "negative token " + std::to_string(t));
        max_id = std::max(max_id, t);
      }
      bags.push_back(frames[i]->tokens);
    }
    index_ = TfidfIndex(max_id + 1, TfidfScore::Cosine);
    index_.train(bags);
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(index_.trained(), name());
    std::vector<int> bag;
    bag.reserve(query.tokens.size());
    for (int t : query.tokens) {
      require(t >= 0, "percepts_tfidf peer: query", "negative token " + std::to_string(t));
      if (t < index_.vocabulary_size()) bag.push_back(t);
    }
    return index_.similarities(bag);
  }

 private:
  TfidfIndex index_{1, TfidfScore::Cosine};
};

// Votes of the query's windows per training frame, as a share of its windows (votes of -1 or
// beyond the training list count for no frame).
class WindowNnPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "window_nn"; }
  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    frames_ = frames.size();
  }
  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(frames_ > 0, name());
    std::vector<double> sim(frames_, 0.0);
    for (int v : query.votes)
      if (v >= 0 && static_cast<size_t>(v) < frames_) sim[static_cast<size_t>(v)] += 1.0;
    if (!query.votes.empty())
      for (double& x : sim) x /= double(query.votes.size());
    return sim;
  }

 private:
  size_t frames_ = 0;
};

}  // namespace

std::unique_ptr<RetrievalPeer> make_percepts_tfidf_peer() { return std::make_unique<PerceptsTfidfPeer>(); }
std::unique_ptr<RetrievalPeer> make_window_nn_peer() { return std::make_unique<WindowNnPeer>(); }

}  // namespace wmscene::eval::detail
