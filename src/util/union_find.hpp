// Disjoint sets over 0..n-1 with path halving: the one union-find of the project (the graph
// segmentation of features/segment.cpp, the cut of percepts/cluster.cpp and the approximate
// MST's Kruskal step). Callers keep what they need per set (sizes, weights) beside it and link
// roots themselves, so each rule decides which root stays.
#pragma once
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

namespace wmscene::util {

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

}  // namespace wmscene::util
