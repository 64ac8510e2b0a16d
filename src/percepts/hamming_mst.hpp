// The exact minimum spanning tree of keypoint rows (features/keypoints.hpp) under the distance
// those rows have in a FeatureSet, sqrt(Hamming) / 256 (features::bits_distance): the same tree as
// minimum_spanning_tree on the set (a monotone map of the weights keeps every comparison), at
// the cost of four popcounts a pair instead of a sparse dot product.
#pragma once
#include <vector>

#include "features/keypoints.hpp"
#include "percepts/mst.hpp"

namespace wmscene::percepts {

// Prim's algorithm over the complete graph, O(n) memory. Deterministic whatever the threads:
// the next vertex is the one of least distance to the tree (ties: the smaller row), a vertex
// keeps its first best parent. Edge weights are bits_distance(Hamming). A stop request (SIGINT /
// SIGTERM) ends it with util::Interrupted.
Mst hamming_spanning_tree(const std::vector<features::OrbBits>& rows, int threads = 2);

}  // namespace wmscene::percepts
