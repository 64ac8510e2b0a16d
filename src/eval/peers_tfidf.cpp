// TfidfIndex (eval/peers.hpp): TF-IDF weighting over bags of word ids, the L1 and cosine scores
// (orb_bow's words, percepts_tfidf's percepts).
#include <algorithm>
#include <cmath>

#include "eval/peers.hpp"
#include "util/error.hpp"

namespace wmscene::eval {

using util::require;

TfidfIndex::TfidfIndex(int vocabulary_size, TfidfScore score) : vocabulary_size_(vocabulary_size), score_(score) {
  require(vocabulary_size > 0, "TfidfIndex", "vocabulary size must be > 0, got " + std::to_string(vocabulary_size));
}

void TfidfIndex::train(const std::vector<std::vector<int>>& documents) {
  require(!documents.empty(), "TfidfIndex::train", "no documents");
  std::vector<int64_t> containing(static_cast<size_t>(vocabulary_size_), 0);
  std::vector<int> last_seen(static_cast<size_t>(vocabulary_size_), -1);
  for (size_t d = 0; d < documents.size(); ++d) {
    for (int w : documents[d]) {
      require(w >= 0 && w < vocabulary_size_, "TfidfIndex::train",
              "document " + std::to_string(d) + " has word id " + std::to_string(w) + " outside [0, " +
                  std::to_string(vocabulary_size_) + ")");
      if (last_seen[static_cast<size_t>(w)] != static_cast<int>(d)) {
        last_seen[static_cast<size_t>(w)] = static_cast<int>(d);
        ++containing[static_cast<size_t>(w)];
      }
    }
  }
  const double n = static_cast<double>(documents.size());
  idf_.assign(static_cast<size_t>(vocabulary_size_), 0.0);
  for (size_t w = 0; w < idf_.size(); ++w)
    if (containing[w] > 0) idf_[w] = std::log(n / static_cast<double>(containing[w]));
  document_vectors_.clear();
  document_vectors_.reserve(documents.size());
  for (const auto& doc : documents) document_vectors_.push_back(vector(doc));
}

SparseVector TfidfIndex::vector(const std::vector<int>& bag) const {
  if (!trained()) throw util::Error("TfidfIndex::vector: not trained");
  std::vector<int> sorted(bag);
  std::sort(sorted.begin(), sorted.end());
  require(sorted.empty() || (sorted.front() >= 0 && sorted.back() < vocabulary_size_), "TfidfIndex::vector",
          "word id outside [0, " + std::to_string(vocabulary_size_) + ")");
  SparseVector v;
  const double total = static_cast<double>(sorted.size());
  double norm = 0.0;
  for (size_t i = 0; i < sorted.size();) {
    size_t j = i;
    while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
    const double weight = static_cast<double>(j - i) / total * idf_[static_cast<size_t>(sorted[i])];
    if (weight != 0.0) {
      v.emplace_back(sorted[i], weight);
      norm += score_ == TfidfScore::L1 ? std::abs(weight) : weight * weight;
    }
    i = j;
  }
  if (norm > 0.0) {
    if (score_ == TfidfScore::Cosine) norm = std::sqrt(norm);
    for (auto& e : v) e.second /= norm;
  }
  return v;
}

double TfidfIndex::score(const SparseVector& a, const SparseVector& b) const {
  double s = 0.0;
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (a[i].first < b[j].first) {
      ++i;
    } else if (b[j].first < a[i].first) {
      ++j;
    } else {
      const double x = a[i].second, y = b[j].second;
      s += score_ == TfidfScore::L1 ? std::abs(x) + std::abs(y) - std::abs(x - y) : x * y;
      ++i;
      ++j;
    }
  }
  return score_ == TfidfScore::L1 ? 0.5 * s : s;
}

std::vector<double> TfidfIndex::similarities(const std::vector<int>& bag) const {
  const SparseVector q = vector(bag);
  std::vector<double> out(document_vectors_.size());
  for (size_t d = 0; d < out.size(); ++d) out[d] = score(q, document_vectors_[d]);
  return out;
}
}  // namespace wmscene::eval
