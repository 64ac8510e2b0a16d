// Blobs and chunks from a grid of window labels (DESIGN.md: connected components of equal
// labels on the window grid; one chunk per blob). Label 0 = unassigned: never a blob.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace wmscene::scene {

struct LabelGrid {
  int cols = 0, rows = 0;
  std::vector<int32_t> labels;  // rows x cols, row-major, 0 = unassigned
  int32_t at(int c, int r) const { return labels[static_cast<size_t>(r) * cols + c]; }
};

struct BlobOptions {
  int connectivity = 4;   // 4 or 8 neighbours on the window grid
  int min_blob_size = 1;  // blobs with fewer windows give no chunk
  // true: one chunk per percept present (its kept blobs merged: areas summed, boxes joined,
  // centroid area-weighted), the chunk-set size of bag-of-percepts; false: one chunk per blob
  // (DESIGN.md, the paper).
  bool merge_percepts = false;
  void Check() const;     // InputError naming --connectivity / --min-blob-size
};

struct Chunk {
  int32_t percept = 0;      // the blob's label (percept id)
  int area = 0;             // windows in the blob
  int col0 = 0, row0 = 0;   // bounding box on the grid, inclusive
  int col1 = 0, row1 = 0;
  double centroid_col = 0, centroid_row = 0;
  int blob = 0;             // index into the blob-id grid
};

// Connected components in row-major scan order; chunks sorted by (percept, first window).
// blob_ids (optional): per window, the index of its chunk, -1 for unassigned or dropped.
// With merge_percepts the kept blobs of a percept form one chunk (chunks sorted by percept).
std::vector<Chunk> find_chunks(const LabelGrid& grid, const BlobOptions& opts,
                               std::vector<int32_t>* blob_ids = nullptr);

// Keeps the k chunks of highest score (score[i] of chunks[i]; ties to the earlier chunk), in
// their order, and renumbers blob_ids (when given) to match: a dropped chunk's windows get -1.
// k <= 0 or k >= chunks keeps every chunk.
void keep_top_chunks(std::vector<Chunk>& chunks, const std::vector<double>& score, int k,
                     std::vector<int32_t>* blob_ids = nullptr);

}  // namespace wmscene::scene
