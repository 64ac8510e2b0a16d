#include "index/search_tree.hpp"

#include <algorithm>
#include <deque>
#include <queue>
#include <string>

#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::index {

void SearchTreeOptions::Check() const {
  util::require(branching >= 2 && branching <= 64, "SearchTreeOptions.branching", "must be in 2..64");
  util::require(leaf_size >= 1, "SearchTreeOptions.leaf_size", "must be at least 1");
  util::require(checks >= 1, "SearchTreeOptions.checks", "must be at least 1");
  util::require(max_depth >= 1, "SearchTreeOptions.max_depth", "must be at least 1");
}

SearchTree::SearchTree(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                       TreeArrays arrays, const SearchTreeOptions& options)
    : db_(std::move(db)), labels_(std::move(labels)), options_(options), dist_(*db_), t_(std::move(arrays)) {}

SearchTree::SearchTree(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                       const SearchTreeOptions& options)
    : SearchTree(std::move(db), std::move(labels), TreeArrays{}, options) {
  options_.Check();
  db_->Check("SearchTree database");
  util::require(db_->rows() >= 1, "SearchTree database", "has no rows");
  util::require(labels_.size() == db_->rows(), "SearchTree labels", "length differs from the database rows");
  for (int l : labels_) util::require(l >= 0, "SearchTree labels", "negative label");
  build();
}

void SearchTree::build() {
  TreeArrays& t = t_;
  t.branching = options_.branching;
  t.leaf_size = options_.leaf_size;
  auto add_node = [&](int64_t centre) {
    t.centre.push_back(centre);
    t.child_begin.push_back(0);
    t.child_count.push_back(0);
    t.member_begin.push_back(0);
    t.member_count.push_back(0);
    t.label.push_back(-1);
    return t.centre.size() - 1;
  };
  struct Pending {
    size_t node;
    std::vector<uint32_t> rows;
    int depth;
  };
  util::Rng rng(options_.seed);
  std::deque<Pending> queue;
  {
    std::vector<uint32_t> all(db_->rows());
    for (size_t r = 0; r < all.size(); ++r) all[r] = static_cast<uint32_t>(r);
    queue.push_back({add_node(-1), std::move(all), 0});
  }
  const int B = options_.branching;
  std::vector<double> best_d;
  std::vector<int> best_c;
  while (!queue.empty()) {
    Pending p = std::move(queue.front());
    queue.pop_front();
    const int first = labels_[p.rows.front()];
    const bool pure = std::all_of(p.rows.begin(), p.rows.end(), [&](uint32_t r) { return labels_[r] == first; });
    std::vector<std::vector<uint32_t>> groups;
    std::vector<int64_t> centres;
    if (!pure && p.rows.size() > static_cast<size_t>(options_.leaf_size) && p.depth < options_.max_depth) {
      for (int attempt = 0; attempt < 8; ++attempt) {
        centres.clear();
        while (centres.size() < static_cast<size_t>(B)) {
          const int64_t c = p.rows[rng.below(p.rows.size())];
          if (std::find(centres.begin(), centres.end(), c) == centres.end()) centres.push_back(c);
        }
        best_d.assign(p.rows.size(), std::numeric_limits<double>::infinity());
        best_c.assign(p.rows.size(), 0);
        for (int j = 0; j < B; ++j) {
          dist_.load(*db_, centres[j]);
          for (size_t i = 0; i < p.rows.size(); ++i) {
            const double d = dist_(p.rows[i]);
            if (d < best_d[i]) {
              best_d[i] = d;
              best_c[i] = j;
            }
          }
        }
        groups.assign(B, {});
        for (size_t i = 0; i < p.rows.size(); ++i) groups[best_c[i]].push_back(p.rows[i]);
        const int nonempty = static_cast<int>(std::count_if(groups.begin(), groups.end(), [](const auto& g) { return !g.empty(); }));
        if (nonempty >= 2) break;
        groups.clear();  // all rows at one centre (duplicates): draw again
      }
    }
    if (groups.empty()) {
      t.member_begin[p.node] = static_cast<int64_t>(t.members.size());
      t.member_count[p.node] = static_cast<int64_t>(p.rows.size());
      t.members.insert(t.members.end(), p.rows.begin(), p.rows.end());
      t.label[p.node] = pure ? first : -1;
      continue;
    }
    t.child_begin[p.node] = static_cast<int64_t>(t.centre.size());
    for (int j = 0; j < B; ++j) {
      if (groups[j].empty()) continue;
      ++t.child_count[p.node];
      queue.push_back({add_node(centres[j]), std::move(groups[j]), p.depth + 1});
    }
  }
}

SearchTree SearchTree::from_arrays(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                                   TreeArrays arrays, const SearchTreeOptions& options) {
  options.Check();
  util::require(db != nullptr, "search_tree", "no database");
  SearchTree tree(std::move(db), std::move(labels), std::move(arrays), options);
  tree.options_.branching = tree.t_.branching;
  tree.options_.leaf_size = tree.t_.leaf_size;
  tree.validate();
  return tree;
}

void SearchTree::validate() const {
  const TreeArrays& t = t_;
  auto bad = [](const std::string& field, const std::string& why) {
    throw util::InputError("search_tree/" + field + ": " + why);
  };
  const size_t rows = db_->rows();
  if (labels_.size() != rows) bad("labels", "length " + std::to_string(labels_.size()) + ", expected " + std::to_string(rows));
  if (rows == 0) bad("members", "the database has no rows");
  if (t.branching < 2 || t.branching > 64) bad("branching", "must be in 2..64");
  if (t.leaf_size < 1) bad("leaf_size", "must be at least 1");
  const size_t nodes = t.centre.size();
  if (nodes == 0) bad("centre", "no nodes");
  auto shape = [&](const std::string& field, size_t len) {
    if (len != nodes) bad(field, "length " + std::to_string(len) + ", expected " + std::to_string(nodes) + " (nodes)");
  };
  shape("child_begin", t.child_begin.size());
  shape("child_count", t.child_count.size());
  shape("member_begin", t.member_begin.size());
  shape("member_count", t.member_count.size());
  shape("label", t.label.size());
  if (t.members.size() != rows)
    bad("members", "length " + std::to_string(t.members.size()) + ", expected " + std::to_string(rows) + " (database rows)");
  std::vector<uint8_t> parents(nodes, 0), row_seen(rows, 0);
  std::vector<uint8_t> covered(t.members.size(), 0);
  for (size_t i = 0; i < nodes; ++i) {
    const std::string at = " at node " + std::to_string(i);
    if (i == 0 ? t.centre[i] != -1 : (t.centre[i] < 0 || static_cast<size_t>(t.centre[i]) >= rows))
      bad("centre", (i == 0 ? "root must be -1" : "row out of range") + at);
    const int32_t cc = t.child_count[i];
    if (cc < 0 || cc > t.branching) bad("child_count", "outside 0..branching" + at);
    if (t.label[i] < -1) bad("label", "below -1" + at);
    if (cc > 0) {
      const int64_t b = t.child_begin[i];
      if (b <= static_cast<int64_t>(i) || b >= static_cast<int64_t>(nodes) || b + cc > static_cast<int64_t>(nodes))
        bad("child_begin", "child index out of range" + at);
      if (t.member_count[i] != 0) bad("member_count", "inner node with members" + at);
      if (t.label[i] != -1) bad("label", "inner node with a label" + at);
      for (int64_t c = b; c < b + cc; ++c)
        if (++parents[c] > 1) bad("child_begin", "node " + std::to_string(c) + " has two parents");
    } else {
      const int64_t b = t.member_begin[i], c = t.member_count[i];
      if (c < 1 || b < 0 || b > static_cast<int64_t>(t.members.size()) - c)
        bad("member_begin", "leaf member range out of range" + at);
      for (int64_t k = b; k < b + c; ++k) {
        if (covered[k]++) bad("member_begin", "leaf member ranges overlap" + at);
        const int64_t r = t.members[k];
        if (r < 0 || static_cast<size_t>(r) >= rows) bad("members", "row out of range" + at);
        if (row_seen[r]++) bad("members", "row " + std::to_string(r) + " in two leaves");
      }
    }
  }
  for (size_t i = 0; i < nodes; ++i)
    if (t.child_count[i] == 0 && t.label[i] >= 0)
      for (int64_t k = t.member_begin[i]; k < t.member_begin[i] + t.member_count[i]; ++k)
        if (labels_[t.members[k]] != t.label[i]) bad("label", "pure leaf holds another label at node " + std::to_string(i));
  for (size_t i = 1; i < nodes; ++i)
    if (parents[i] != 1) bad("child_begin", "node " + std::to_string(i) + " is not reachable from the root");
  for (int l : labels_)
    if (l < 0) bad("labels", "negative label");
}

size_t SearchTree::leaves() const {
  return static_cast<size_t>(std::count(t_.child_count.begin(), t_.child_count.end(), 0));
}

int SearchTree::depth() const {
  std::vector<int> level(nodes(), 0);
  int deepest = 0;
  for (size_t i = 0; i < nodes(); ++i)
    for (int32_t c = 0; c < t_.child_count[i]; ++c) {
      level[t_.child_begin[i] + c] = level[i] + 1;
      deepest = std::max(deepest, level[i] + 1);
    }
  return deepest;
}

Neighbour SearchTree::search(const features::FeatureSet& q, size_t row) const {
  return search(q, row, options_.checks);
}

Neighbour SearchTree::search(const features::FeatureSet& q, size_t row, int checks) const {
  dist_.check_layout(q);
  dist_.load(q, row);
  Neighbour best;
  uint32_t count = 0;
  auto search_leaf = [&](size_t node) {
    const int64_t b = t_.member_begin[node], e = b + t_.member_count[node];
    for (int64_t k = b; k < e; ++k) {
      const int64_t r = t_.members[k];
      const double d = dist_(r);
      ++count;
      if (d < best.distance || (d == best.distance && r < best.index)) {
        best.distance = d;
        best.index = r;
      }
    }
  };
  if (checks <= 1) {
    size_t node = 0;
    double node_d = std::numeric_limits<double>::infinity();
    while (t_.child_count[node] > 0) {
      size_t next = 0;
      double nd = std::numeric_limits<double>::infinity();
      for (int32_t c = 0; c < t_.child_count[node]; ++c) {
        const size_t child = t_.child_begin[node] + c;
        const double d = dist_(t_.centre[child]);
        ++count;
        if (d < nd) nd = d, next = child;
      }
      node = next;
      node_d = nd;
    }
    if (t_.label[node] >= 0 && node != 0) {
      best.index = t_.centre[node];
      best.distance = node_d;
      best.label = t_.label[node];
      best.distance_computations = count;
      return best;
    }
    search_leaf(node);
  } else {
    using Branch = std::pair<double, size_t>;
    std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>> heap;
    heap.push({0.0, 0});
    int leaves_done = 0;
    while (!heap.empty() && leaves_done < checks) {
      size_t node = heap.top().second;
      heap.pop();
      while (t_.child_count[node] > 0) {
        size_t next = 0;
        double nd = std::numeric_limits<double>::infinity();
        const size_t b = t_.child_begin[node];
        std::vector<double> ds(t_.child_count[node]);
        for (int32_t c = 0; c < t_.child_count[node]; ++c) {
          ds[c] = dist_(t_.centre[b + c]);
          ++count;
          if (ds[c] < nd) nd = ds[c], next = b + c;
        }
        for (int32_t c = 0; c < t_.child_count[node]; ++c)
          if (b + c != next) heap.push({ds[c], b + c});
        node = next;
      }
      search_leaf(node);
      ++leaves_done;
    }
  }
  best.label = best.index >= 0 ? labels_[best.index] : 0;
  best.distance_computations = count;
  return best;
}

}  // namespace wmscene::index
