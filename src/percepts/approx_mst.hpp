// Approximate minimum spanning tree for large row counts (issue 17), beside the exact Prim of
// mst.hpp and with its distance and lower bounds (bounds.hpp):
//  1. a k-nearest-neighbour graph. First lists: each row's neighbouring rows (neighbouring
//     windows of a frame: along its row, and above and below when grid_cols is given), then the
//     project's search tree (index::SearchTree, hierarchical k-means over the same distance,
//     built over every row): the row's own leaf and best-bin-first over checks - 1 more, a
//     leaf's members filtered by the lower bound before an exact distance. Then NN-descent
//     rounds (Dong, Charikar & Li 2011: the neighbours of a row's neighbours are candidates, the
//     scalar lower bound before each exact distance). The tree alone finds too few true
//     neighbours on real frames (a weight 21% above the exact tree's on the hallway frames with
//     8 leaves; docs/performance.md "Approximate MST");
//  2. Kruskal with a union-find on that graph: a forest;
//  3. the pieces the forest leaves apart joined by their exact nearest pairs: the exact Prim of
//     mst.hpp with the forest as forced edges (MstOptions::forced) scans only the rows outside
//     the pieces already joined, so the result is always a spanning tree, and the exact MST
//     whenever the forest is part of one (k >= n - 1 with checks >= the tree's leaves).
// Deterministic for a seed (the tree's centre draws); the number of threads does not change it
// (each round reads the last round's lists and writes new ones).
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "features/feature_set.hpp"
#include "percepts/mst.hpp"

namespace wmscene::percepts {

// The kNN graph's rows split over cooperating processes (build-model's MPI ranks, docs/scale.md),
// each holding the same rows and options: part p computes the lists of the rows
// share_rows(n, p, parts) from the tree and in every NN-descent round, and exchange() then gives
// every part every row's lists. The graph, and so the tree, is the one of a single process (each
// round reads only the last round's lists). After the graph part 0 goes on alone (Kruskal, the
// exact joins); the others return without a tree.
struct KnnShare {
  int part = 0;
  int parts = 1;
  // Collective, called by every part with the same k: nbr and dist (n x k each, row-major) and
  // fresh (n x k) hold this part's rows on entry and every row on return; sums holds this part's
  // counts on entry and their sums over the parts on return.
  std::function<void(std::vector<uint32_t>& nbr, std::vector<double>& dist, std::vector<uint8_t>& fresh, int k,
                     std::array<uint64_t, 2>& sums)>
      exchange;
  // Called once on every part after the graph's last exchange: the parts need each other no more.
  std::function<void()> release;
  // Throws InputError naming the field.
  void Check() const;
};

// Rows first .. last - 1 of part p of n rows in `parts` contiguous blocks (sizes differ by 1 at most).
std::pair<size_t, size_t> share_rows(size_t n, int part, int parts);

struct ApproxMstOptions {
  int k = 10;          // neighbours per row in the graph (--mst-k)
  int checks = 2;      // search-tree leaves searched per row (its own leaf, then best-bin-first)
  int window = 10;     // rows q - window .. q + window are candidates of row q (neighbouring windows)
  int grid_cols = 0;   // > 0: windows a frame row (rows stacked frame by frame): the rows above and below too
  int rounds = 8;      // NN-descent rounds at most (0: the tree's lists only)
  double min_change = 0.001;  // ... ending when fewer than this share of the n x k entries changed
  int random = 2;      // NN-descent: rows drawn at random offered to each row in every round
  int branching = 4;   // search tree: centres per node
  int leaf_size = 128; // search tree: largest leaf
  uint64_t seed = 1;   // search tree: seed of the centre draws
  const KnnShare* share = nullptr;  // set: the graph's rows split over processes (KnnShare)
  // Throws InputError naming the field.
  void Check() const;
};

// The approximate tree (edges, total weight, stats as the exact one; the kNN stage in
// stats.knn_*). options: threads and bound groups as for the exact tree; core_k must be 0 and
// forced unset (InputError otherwise: mutual reachability needs exact core distances). A stop
// request (SIGINT / SIGTERM, util/signals.hpp) ends the kNN stage with util::Interrupted. With
// approx.share, a part other than 0 returns no edges, only the kNN stage's stats.
Mst approximate_spanning_tree(const features::FeatureSet& set, const MstOptions& options = {},
                              const ApproxMstOptions& approx = {});

// --mst: "exact", "approx" or "auto" (exact up to kAutoExactRows rows, approx above; the
// measurement behind the threshold is in docs/performance.md "Approximate MST").
constexpr size_t kAutoExactRows = 100000;
void check_mst_method(const std::string& method, const std::string& where);
// Whether method picks the approximate tree for this many rows.
bool approx_chosen(const std::string& method, size_t rows);

// The tree the method picks for set's rows: minimum_spanning_tree or approximate_spanning_tree.
Mst spanning_tree(const features::FeatureSet& set, const std::string& method, const MstOptions& options = {},
                  const ApproxMstOptions& approx = {});

}  // namespace wmscene::percepts
