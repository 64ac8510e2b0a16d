#include "index/search_tree.hpp"

#include <algorithm>
#include <deque>
#include <limits>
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
  util::require(centre_trials >= 1 && centre_trials <= 1000, "SearchTreeOptions.centre_trials", "must be in 1..1000");
  util::require(spill >= 0.0 && spill <= 10.0, "SearchTreeOptions.spill", "must be in 0..10");
  util::require(max_leaves >= 1, "SearchTreeOptions.max_leaves", "must be at least 1");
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
  pack();
}

void SearchTree::pack() {
  leaf_rows_ = PackedRows::of(*db_, t_.members);
  centre_rows_ = PackedRows::of(*db_, t_.centre);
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
  std::vector<double> cand_d;
  std::vector<int> best_c, cand_c;
  while (!queue.empty()) {
    Pending p = std::move(queue.front());
    queue.pop_front();
    const int first = labels_[p.rows.front()];
    const bool pure = std::all_of(p.rows.begin(), p.rows.end(), [&](uint32_t r) { return labels_[r] == first; });
    std::vector<std::vector<uint32_t>> groups;
    std::vector<int64_t> centres;
    if (!pure && p.rows.size() > static_cast<size_t>(options_.leaf_size) && p.depth < options_.max_depth) {
      std::vector<int64_t> trial;
      double best_cost = std::numeric_limits<double>::infinity();
      int done = 0;
      for (int attempt = 0; attempt < 8 * options_.centre_trials && done < options_.centre_trials; ++attempt) {
        trial.clear();
        while (trial.size() < static_cast<size_t>(B)) {
          const int64_t c = p.rows[rng.below(p.rows.size())];
          if (std::find(trial.begin(), trial.end(), c) == trial.end()) trial.push_back(c);
        }
        cand_d.assign(p.rows.size(), std::numeric_limits<double>::infinity());
        cand_c.assign(p.rows.size(), 0);
        for (int j = 0; j < B; ++j) {
          dist_.load(*db_, trial[j]);
          for (size_t i = 0; i < p.rows.size(); ++i) {
            const double d = dist_(p.rows[i]);
            if (d < cand_d[i]) {
              cand_d[i] = d;
              cand_c[i] = j;
            }
          }
        }
        std::vector<size_t> sizes(B, 0);
        for (int c : cand_c) ++sizes[c];
        if (std::count_if(sizes.begin(), sizes.end(), [](size_t z) { return z > 0; }) < 2)
          continue;  // all rows at one centre (duplicates): draw again
        ++done;
        double cost = 0.0;
        for (double d : cand_d) cost += d;
        if (cost < best_cost) {
          best_cost = cost;
          centres = trial;
          best_c.swap(cand_c);
        }
      }
      if (!centres.empty()) {
        groups.assign(B, {});
        for (size_t i = 0; i < p.rows.size(); ++i) groups[best_c[i]].push_back(p.rows[i]);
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

SearchTree SearchTree::validated(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                                 TreeArrays arrays, const SearchTreeOptions& options) {
  options.Check();
  util::require(db != nullptr, "search_tree", "no database");
  SearchTree tree(std::move(db), std::move(labels), std::move(arrays), options);
  tree.options_.branching = tree.t_.branching;
  tree.options_.leaf_size = tree.t_.leaf_size;
  tree.validate();
  return tree;
}

SearchTree SearchTree::from_arrays(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                                   TreeArrays arrays, const SearchTreeOptions& options) {
  SearchTree tree = validated(std::move(db), std::move(labels), std::move(arrays), options);
  tree.pack();
  return tree;
}

void SearchTree::check_arrays(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                              TreeArrays arrays, const SearchTreeOptions& options) {
  (void)validated(std::move(db), std::move(labels), std::move(arrays), options);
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

Neighbour SearchTree::search(const features::FeatureSet& q, size_t row, int checks, double gate) const {
  dist_.check_layout(q);
  dist_.load(q, row);
  Neighbour best;
  uint32_t count = 0;
  auto offer = [&](double d, int64_t r) {
    if (d < best.distance || (d == best.distance && r < best.index)) {
      best.distance = d;
      best.index = r;
    }
  };
  auto search_leaf = [&](size_t node) {
    const int64_t b = t_.member_begin[node], e = b + t_.member_count[node];
    for (int64_t k = b; k < e; ++k) offer(dist_(leaf_rows_, k), t_.members[k]);
    count += static_cast<uint32_t>(e - b);
  };
  double ds[64];
  auto centre_distances = [&](size_t node) {
    const size_t b = t_.child_begin[node];
    size_t next = b;
    for (int32_t c = 0; c < t_.child_count[node]; ++c) {
      ds[c] = dist_(centre_rows_, b + c);
      if (ds[c] < ds[next - b]) next = b + c;
    }
    count += t_.child_count[node];
    return next;
  };
  if (checks <= 1 && options_.spill <= 0.0) {
    // The paper: greedy descent; a pure leaf answers with its label (and its centre).
    size_t node = 0;
    double node_d = std::numeric_limits<double>::infinity();
    while (t_.child_count[node] > 0) {
      const size_t next = centre_distances(node);
      node_d = ds[next - t_.child_begin[node]];
      node = next;
    }
    if (t_.label[node] >= 0 && node != 0 && node_d <= gate) {
      best.index = t_.centre[node];
      best.distance = node_d;
      best.label = t_.label[node];
      best.distance_computations = count;
      return best;
    }
    search_leaf(node);
  } else if (checks <= 1) {
    // Spill descent: the nearest child and every child within (1 + spill) of it, nearest first,
    // up to max_leaves leaves. A pure leaf counts with its centre's distance and its label.
    int leaves_left = options_.max_leaves;
    int pure_label = -1;
    struct Frame {
      size_t node;
      double d;
    };
    std::vector<Frame> stack{{0, std::numeric_limits<double>::infinity()}};
    while (!stack.empty() && leaves_left > 0) {
      const Frame f = stack.back();
      stack.pop_back();
      if (t_.child_count[f.node] == 0) {
        --leaves_left;
        if (t_.label[f.node] >= 0 && f.node != 0 && f.d <= gate) {
          const int64_t r = t_.centre[f.node];
          if (f.d < best.distance || (f.d == best.distance && r < best.index)) {
            best.distance = f.d;
            best.index = r;
            pure_label = t_.label[f.node];
          }
        } else {
          const int64_t before = best.index;
          search_leaf(f.node);
          if (best.index != before) pure_label = -1;
        }
        continue;
      }
      const size_t b = t_.child_begin[f.node];
      const size_t next = centre_distances(f.node);
      const double limit = ds[next - b] * (1.0 + options_.spill);
      // Push the spilled children farthest first so the nearest is popped first.
      Frame order[64];
      int m = 0;
      for (int32_t c = 0; c < t_.child_count[f.node]; ++c)
        if (b + c != next && ds[c] <= limit) order[m++] = {b + c, ds[c]};
      std::sort(order, order + m, [](const Frame& x, const Frame& y) { return x.d > y.d || (x.d == y.d && x.node > y.node); });
      for (int k = 0; k < m; ++k) stack.push_back(order[k]);
      stack.push_back({next, ds[next - b]});
    }
    best.label = pure_label >= 0 ? pure_label : (best.index >= 0 ? labels_[best.index] : 0);
    best.distance_computations = count;
    return best;
  } else {
    using Branch = std::pair<double, size_t>;
    std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>> heap;
    heap.push({0.0, 0});
    int leaves_done = 0;
    while (!heap.empty() && leaves_done < checks) {
      size_t node = heap.top().second;
      heap.pop();
      while (t_.child_count[node] > 0) {
        const size_t b = t_.child_begin[node];
        const size_t next = centre_distances(node);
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
