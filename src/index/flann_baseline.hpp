// FLANN's hierarchical clustering index (random centres) on the same database, as a baseline
// for the benchmark. FLANN needs dense vectors; it gets a reduced dense form that keeps the
// DESIGN.md distance exact: the histogram bins occupied by any database row, one residual
// dimension (for a query: the L2 norm of its counts in bins no database row uses; 0 for the
// database), then the T texture values. A custom FLANN distance computes L2 on the first part
// plus L1 on the texture.
#pragma once
#include <memory>
#include <vector>

#include "index/nearest.hpp"

namespace wmscene::index {

struct FlannOptions {
  int branching = 3;      // FLANN "branching"
  int leaf_size = 50;     // FLANN "leaf_max_size"
  int trees = 1;          // FLANN "trees"
  int checks = 32;        // FLANN SearchParams.checks (rows compared at leaves, at least)
  unsigned seed = 1;      // flann::seed_random (FLANN draws with std::rand)
  void Check() const;     // throws InputError naming the field
};

class FlannBaseline : public NearestNeighbour {
 public:
  FlannBaseline(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels,
                const FlannOptions& options = {});
  ~FlannBaseline() override;
  Neighbour search(const features::FeatureSet& query, size_t row) const override;
  Neighbour search(const features::FeatureSet& query, size_t row, int checks) const;
  size_t dense_dims() const;  // the reduced dimension FLANN sees

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmscene::index
