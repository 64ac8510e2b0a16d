// Exact minimum spanning tree over all rows of a FeatureSet with the DESIGN.md distance
// (Prim's algorithm, O(n) memory, no n x n matrix, several threads), optionally on the
// mutual-reachability distance max(d(a, b), core(a), core(b)).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::percepts {

struct MstEdge;

struct MstOptions {
  int threads = 2;                  // worker threads (std::thread); 1 runs in the caller
  bool lower_bound_filter = true;   // skip pairs whose cheap lower bound is not below the current best (same tree)
  int core_k = 0;                   // > 0: mutual-reachability tree, core = distance to the k-th nearest other row
  int hist_groups = 32;             // histogram bins hashed into this many groups for the bound
  int texture_groups = 16;          // texture values summed in this many groups for the bound (<= T)
  // Edges known to belong to an MST of these rows (a forest; plain distance only): each piece
  // they connect joins the tree whole, so Prim's scan runs over far fewer outside rows when the
  // pieces are large. The MST of a superset restricted to a subset of its rows is such a forest
  // (cut property), which makes one leave-one-out fold's tree cheap (restricted_forest below).
  const std::vector<MstEdge>* forced = nullptr;
  // Throws InputError naming the field.
  void Check() const;
};

struct MstEdge {
  uint32_t u = 0, v = 0;  // row indices; v joined the tree through u
  double weight = 0.0;    // d(u, v) (mutual reachability when core_k > 0)
};

struct MstStats {
  uint64_t pairs = 0;        // (tree vertex, outside vertex) pairs considered
  uint64_t hist_exact = 0;   // pairs whose exact histogram term was computed
  uint64_t full_exact = 0;   // pairs whose full exact distance was computed
  uint64_t core_pairs = 0;   // pairs considered for the core distances
  uint64_t core_exact = 0;   // exact distances computed for the core distances
  double seconds = 0.0;      // Prim's loop
  double core_seconds = 0.0; // core distances (0 without core_k)
  // The approximate tree (approx_mst.hpp; 0 for the exact one):
  uint64_t knn_exact = 0;    // exact distances of the k-nearest-neighbour search (tree centres included)
  uint64_t knn_pieces = 0;   // pieces the kNN graph's forest left apart (joined by Prim's exact scan)
  double knn_seconds = 0.0;  // search tree and kNN graph
};

struct Mst {
  std::vector<MstEdge> edges;          // n - 1 edges in the order Prim added them (row 0 first)
  double total_weight = 0.0;           // sum of the weights
  std::vector<double> core_distance;   // per row when core_k > 0, else empty
  MstStats stats;
};

// The exact MST. Deterministic: ties in the next vertex go to the smaller row index, a vertex
// keeps its first best parent. Throws InputError when the set is inconsistent or options bad.
Mst minimum_spanning_tree(const features::FeatureSet& set, const MstOptions& options = {});

// The edges of tree (over rows of a superset) whose both ends are in keep (superset row ->
// subset row, or kDropped), renumbered to the subset's rows: a forest of the subset's MST when
// tree is the superset's MST (plain distance).
constexpr uint32_t kDropped = 0xffffffffu;
std::vector<MstEdge> restricted_forest(const std::vector<MstEdge>& tree, const std::vector<uint32_t>& keep);

// Distance of each row to its k-th nearest other row (brute force with the lower-bound filter).
// stats (optional) receives core_pairs / core_exact.
std::vector<double> core_distances(const features::FeatureSet& set, int k, const MstOptions& options = {},
                                   MstStats* stats = nullptr);

}  // namespace wmscene::percepts
