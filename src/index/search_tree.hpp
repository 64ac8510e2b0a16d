// The paper's approximate nearest-neighbour search tree (Section 2.4): at each node
// `branching` centres drawn at random (seeded) from its rows, rows assigned to the nearest
// centre, recursion until a node is pure (one label) or holds <= leaf_size rows. A query
// descends to the nearest centre at each level; a pure leaf gives its label directly, a
// mixed leaf is searched exhaustively. With checks > 1 the search goes on best-bin-first
// (unexplored branches ordered by the query's distance to their centre) over that many
// leaves, searching every reached leaf, pure or not; checks >= leaves() gives the exact NN.
// The search reads a copy of the database laid out leaf by leaf (and the centres node by node),
// so its distance loops run over contiguous memory.
#pragma once
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "index/nearest.hpp"

namespace wmscene::index {

struct SearchTreeOptions {
  int branching = 3;     // centres per node (>= 2)
  int leaf_size = 50;    // a node with at most this many rows is a leaf (>= 1)
  uint64_t seed = 1;     // util::Rng seed for the centre draws
  int checks = 1;        // leaves searched per query (1: the paper's single descent)
  int max_depth = 200;   // a node this deep becomes a leaf whatever its size
  // Centre draws per node: each draw is `branching` random rows; the draw with the smallest
  // sum of row-to-nearest-centre distances is kept (1: the paper's single random draw).
  int centre_trials = 1;
  // Single-descent search (checks = 1) also descends into every child whose centre distance is
  // at most (1 + spill) x the nearest child's (0: the paper's greedy descent). Reached pure
  // leaves count with their centre's distance, mixed leaves are searched; the nearest wins.
  double spill = 0.0;
  int max_leaves = 8;    // with spill > 0: at most this many leaves reached per query (>= 1)
  // Throws InputError naming the field.
  void Check() const;
};

// The tree as flat arrays (what a model file stores). Node 0 is the root; the children of a
// node are the consecutive nodes child_begin .. child_begin + child_count - 1, all with larger
// ids than their parent; a leaf (child_count 0) owns members[member_begin .. + member_count).
struct TreeArrays {
  int32_t branching = 3;
  int32_t leaf_size = 50;
  std::vector<int64_t> centre;        // per node: database row of its centre (-1 for the root)
  std::vector<int64_t> child_begin;   // per node: first child (0 for a leaf)
  std::vector<int32_t> child_count;   // per node: children (0 for a leaf)
  std::vector<int64_t> member_begin;  // per node: first member in `members` (0 for an inner node)
  std::vector<int64_t> member_count;  // per node: leaf rows (0 for an inner node)
  std::vector<int32_t> label;         // per node: label when every row below has it, else -1
  std::vector<int64_t> members;       // database rows, leaf by leaf (each row exactly once)
};

class SearchTree : public NearestNeighbour {
 public:
  // Builds the tree over every database row. labels: one per row (>= 0).
  SearchTree(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
             const SearchTreeOptions& options = {});
  // A tree from stored arrays; validates every field (shapes, child and member bounds, each row
  // in exactly one leaf, acyclic, pure labels consistent) and throws InputError naming it.
  static SearchTree from_arrays(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                                TreeArrays arrays, const SearchTreeOptions& options = {});
  // The same checks without building the tree's search copies (a model loader's validation).
  static void check_arrays(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                           TreeArrays arrays, const SearchTreeOptions& options = {});

  Neighbour search(const features::FeatureSet& query, size_t row) const override;
  // The same with another leaf budget (checks >= 1). gate: a pure leaf answers with its centre
  // only when the centre is within gate; otherwise the leaf is searched, so that a returned
  // distance above gate is the exact distance to the nearest row of the leaves reached (what a
  // gated assignment compares; infinity: the paper's shortcut always).
  Neighbour search(const features::FeatureSet& query, size_t row, int checks,
                   double gate = std::numeric_limits<double>::infinity()) const;

  const TreeArrays& arrays() const { return t_; }
  size_t nodes() const { return t_.centre.size(); }
  size_t leaves() const;
  int depth() const;  // levels below the root of the deepest leaf
  const SearchTreeOptions& options() const { return options_; }

 private:
  SearchTree(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels, TreeArrays arrays,
             const SearchTreeOptions& options);
  void build();
  // The tree over the stored arrays, every index checked (no search copies yet).
  static SearchTree validated(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                              TreeArrays arrays, const SearchTreeOptions& options);
  void validate() const;
  void pack();  // the leaf-ordered and node-ordered copies below

  std::shared_ptr<const features::FeatureSet> db_;
  std::vector<int> labels_;
  SearchTreeOptions options_;
  QueryDistance dist_;
  TreeArrays t_;
  PackedRows leaf_rows_;    // position k: database row members[k] (leaf members contiguous)
  PackedRows centre_rows_;  // position i: the centre row of node i (children contiguous)
};

}  // namespace wmscene::index
