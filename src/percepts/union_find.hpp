// The union-find and the deterministic edge order shared by the cut (cluster.cpp) and the
// approximate MST's Kruskal step (approx_mst.cpp).
#pragma once
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "percepts/mst.hpp"

namespace wmscene::percepts::detail {

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  }
};

// (weight, smaller row, larger row) on edges whose u < v: every rule that walks edges in
// order is deterministic.
inline bool edge_before(const MstEdge& a, const MstEdge& b) {
  if (a.weight != b.weight) return a.weight < b.weight;
  if (a.u != b.u) return a.u < b.u;
  return a.v < b.v;
}

}  // namespace wmscene::percepts::detail
