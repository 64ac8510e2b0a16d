// Nearest-neighbour search in a labelled database of feature rows (DESIGN.md distance).
#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "features/distance.hpp"
#include "features/feature_set.hpp"

namespace wmscene::index {

struct Neighbour {
  int64_t index = -1;                                        // database row (-1: none)
  double distance = std::numeric_limits<double>::infinity(); // d(query, database row)
  int label = 0;                                             // the label the search assigns
  uint32_t distance_computations = 0;                        // exact distances this query cost
};

// One query row of a FeatureSet with the database's layout -> its (approximate) nearest
// labelled database row. Implementations are safe to call from several threads at once.
class NearestNeighbour {
 public:
  virtual ~NearestNeighbour() = default;
  virtual Neighbour search(const features::FeatureSet& query, size_t row) const = 0;
};

using features::texture_l1;  // the texture term (features/distance.hpp)

// A copy of chosen database rows laid out one after another (for sequential distance loops):
// position p holds database row row[p]; its bins and counts are bins/counts[begin[p] ..
// begin[p+1]), its texture texture[p * texture_dims ..), its exact squared count norm sq[p].
// A position with row -1 is empty (never used in a distance).
struct PackedRows {
  int texture_dims = 0;
  std::vector<int64_t> row;
  std::vector<int64_t> begin{0};
  std::vector<int32_t> bins;
  std::vector<int32_t> counts;
  std::vector<int64_t> sq;
  std::vector<float> texture;
  // Packs rows[i] of db at position i (rows[i] == -1: an empty position).
  static PackedRows of(const features::FeatureSet& db, const std::vector<int64_t>& rows);
  size_t size() const { return row.size(); }
};

// Exact distances (features/distance.hpp) from one query row to database rows: the query's
// counts in a per-thread features::HistScatter, the database's squared norms precomputed
// (equal to features::distance bit for bit).
class QueryDistance {
 public:
  explicit QueryDistance(const features::FeatureSet& db);
  // Throws InputError when the query's layout (bins, T, N*N) differs from the database's.
  void check_layout(const features::FeatureSet& query) const;
  const features::FeatureSet& db() const { return db_; }
  // Loads a query row into this thread's scatter array (clears the previous one).
  void load(const features::FeatureSet& query, size_t row) const;
  double operator()(size_t db_row) const;
  // The same distance to position p of a packed copy of the database's rows (bit-identical to
  // operator()(rows.row[p])).
  double operator()(const PackedRows& rows, size_t p) const;

 private:
  const features::FeatureSet& db_;
  std::vector<int64_t> sq_norm_;
};

// Exact search by brute force (ties to the smaller row). The database must outlive it.
class BruteForce : public NearestNeighbour {
 public:
  // labels: one per database row.
  BruteForce(std::shared_ptr<const features::FeatureSet> db, std::vector<int> labels);
  Neighbour search(const features::FeatureSet& query, size_t row) const override;

 private:
  std::shared_ptr<const features::FeatureSet> db_;
  std::vector<int> labels_;
  QueryDistance dist_;
};

}  // namespace wmscene::index
