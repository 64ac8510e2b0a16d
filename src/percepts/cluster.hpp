// Percepts from a minimum spanning tree (DESIGN.md "percepts"; FINDINGS.md on chaining).
//
// Rules (docs/percepts.md):
//  * "condensed" (default): the size-aware condensed tree of HDBSCAN. The single-linkage
//    dendrogram is built from the sorted tree edges (union-find); walking the splits from the
//    longest edge down, a split counts only when both sides hold at least min_cluster_size
//    rows; a smaller side is a set of rows falling out of the cluster. The leaf clusters are
//    the percept cores (every row of the dendrogram node where the leaf cluster was born).
//    Rows outside every core may then join a core (join = "nearest-core"): a row joins the
//    core of its nearest core row q when d(row, q) <= join_factor * scale(core(q)), where
//    scale = the longest MST edge inside that core. By the MST property every outside row is
//    at least that far from the core, so join_factor <= 1 joins nothing. Others get label 0.
//    join = "gate" assigns every row outside the cores to its nearest core row's percept, except
//    the `unassigned` share of all rows farthest from any core (ties kept together); the
//    distance that separates them is the gate (Clustering::gate), which the runtime applies to
//    a window's nearest database row (docs/percepts.md "the gate"). unassigned 0: every row.
//    epsilon > 0 merges the leaf clusters born below that distance into their ancestor born at
//    or above it (HDBSCAN's cluster_selection_epsilon; never into the root): one surface split
//    into several cores by lighting becomes one percept, small isolated clusters stay.
//    select = "eom" replaces the leaves by HDBSCAN's excess-of-mass choice among condensed-tree
//    clusters (never the root, never one above max_cluster_size of the rows).
//  * "longest-edges" (the paper): remove the K - 1 longest edges; the K components are the
//    percepts (every row labelled).
// Labels 1..P are ordered by size (descending), ties by smallest row. Deterministic: edge
// ties are broken by (weight, smaller row, larger row).
#pragma once
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "features/feature_set.hpp"
#include "percepts/mst.hpp"

namespace wmscene::percepts {

// join_search auto: the exact nearest-core join up to this many (outside row, core row) pairs
// (about 100 s on 2 cores; 77 700 real windows are about 1e9 pairs, 1M drive windows 1.6e11).
constexpr double kJoinExactPairs = 1e10;

struct ClusterOptions {
  std::string rule = "condensed";     // "condensed" | "longest-edges"
  double min_cluster_size = 0.01;     // condensed: smallest cluster, a fraction of the rows in (0, 0.5]
  int min_cluster_rows = 0;           // condensed: > 0 sets the smallest cluster in rows instead (at least 2)
  std::string select = "leaf";        // condensed: "leaf" (leaf clusters) | "eom" (excess of mass, capped)
  double max_cluster_size = 0.25;     // eom: no selected cluster holds more than this fraction of the rows
  int clusters = 0;                   // longest-edges: K >= 1 components
  std::string join = "nearest-core";  // condensed: "nearest-core" | "gate" | "none" (how outside rows join cores)
  double join_factor = 1.25;          // nearest-core: multiple of the core's longest internal MST edge
  double unassigned = 0.05;           // gate: share of all rows left unassigned, in [0, 1)
  double epsilon = 0.0;               // condensed, leaf: merge clusters born below this distance (0: off)
  int threads = 2;                    // threads for the join's nearest-core search
  // The join's nearest core row: exact (every core row, bound-filtered), tree (a search tree
  // over the core rows, join_checks leaves a query, best-bin-first: approximate) or auto
  // (exact up to kJoinExactPairs outside x core rows, the tree above).
  std::string join_search = "auto";
  int join_checks = 8;
  // Throws InputError naming the field.
  void Check() const;
};

struct Clustering {
  std::vector<int> labels;          // per row: 0 unassigned, 1..clusters
  int clusters = 0;                 // P
  std::vector<size_t> core_size;    // per percept (index label - 1): rows of its core
  std::vector<double> core_scale;   // per percept: longest MST edge inside the core
  std::vector<double> birth;        // per percept: the split distance where the core was born
  size_t joined = 0;                // rows that joined a core
  size_t min_size = 0;              // min_cluster_size in rows (condensed)
  // join = "gate": the largest nearest-core distance of an assigned row (infinity when every
  // row is assigned); otherwise infinity.
  double gate = std::numeric_limits<double>::infinity();
};

// Cores (condensed) or components (longest-edges) from the tree edges alone; no join.
// n = rows; edges = n - 1 edges of a spanning tree.
Clustering cut_tree(size_t n, const std::vector<MstEdge>& edges, const ClusterOptions& options);

// Applies the join rule to a condensed clustering (changes labels of unassigned rows).
// A stop request (SIGINT / SIGTERM) ends the search with util::Interrupted.
void join_cores(const features::FeatureSet& set, Clustering& clustering, const ClusterOptions& options);

// cut_tree, then join_cores when the rule is condensed and join is nearest-core.
Clustering cluster_percepts(const features::FeatureSet& set, const Mst& tree, const ClusterOptions& options);

// Adjusted Rand index of two labellings of the same rows (Hubert & Arabie 1985): 1 for the same
// partition, about 0 for independent ones. Every label is a class, 0 (unassigned) included.
// 1 when both put every row in one class. InputError when the lengths differ.
double adjusted_rand_index(const std::vector<int>& a, const std::vector<int>& b);

}  // namespace wmscene::percepts
