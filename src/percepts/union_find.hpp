// The union-find (util/union_find.hpp) and the deterministic edge order shared by the cut
// (cluster.cpp) and the approximate MST's Kruskal step (approx_mst.cpp).
#pragma once
#include <cstddef>
#include <cstdint>

#include "percepts/mst.hpp"
#include "util/union_find.hpp"

namespace wmscene::percepts::detail {

using util::UnionFind;

// (weight, smaller row, larger row) on edges whose u < v: every rule that walks edges in
// order is deterministic.
inline bool edge_before(const MstEdge& a, const MstEdge& b) {
  if (a.weight != b.weight) return a.weight < b.weight;
  if (a.u != b.u) return a.u < b.u;
  return a.v < b.v;
}

}  // namespace wmscene::percepts::detail
