#include "scene/blobs.hpp"

#include <algorithm>
#include <numeric>

#include "util/error.hpp"

namespace wmscene::scene {

void BlobOptions::Check() const {
  util::require(connectivity == 4 || connectivity == 8, "--connectivity", "must be 4 or 8");
  util::require(min_blob_size >= 1 && min_blob_size <= 1000000, "--min-blob-size", "must be in 1..1000000");
}

std::vector<Chunk> find_chunks(const LabelGrid& g, const BlobOptions& opts, std::vector<int32_t>* blob_ids) {
  opts.Check();
  if (g.cols < 0 || g.rows < 0 || g.labels.size() != static_cast<size_t>(g.cols) * g.rows)
    throw util::Error("find_chunks: label grid shape does not match its labels");
  const size_t n = g.labels.size();
  std::vector<int32_t> comp(n, -1);
  std::vector<size_t> stack;
  std::vector<Chunk> chunks;
  std::vector<int32_t> first;  // first window of each component
  const int dc8[] = {1, -1, 0, 0, 1, 1, -1, -1}, dr8[] = {0, 0, 1, -1, 1, -1, 1, -1};
  for (size_t start = 0; start < n; ++start) {
    if (g.labels[start] == 0 || comp[start] >= 0) continue;
    const int32_t label = g.labels[start];
    const int id = static_cast<int>(chunks.size());
    Chunk ch;
    ch.percept = label;
    ch.col0 = ch.col1 = static_cast<int>(start % g.cols);
    ch.row0 = ch.row1 = static_cast<int>(start / g.cols);
    double sc = 0, sr = 0;
    comp[start] = id;
    stack.assign(1, start);
    while (!stack.empty()) {
      const size_t i = stack.back();
      stack.pop_back();
      const int c = static_cast<int>(i % g.cols), r = static_cast<int>(i / g.cols);
      ++ch.area;
      sc += c;
      sr += r;
      ch.col0 = std::min(ch.col0, c), ch.col1 = std::max(ch.col1, c);
      ch.row0 = std::min(ch.row0, r), ch.row1 = std::max(ch.row1, r);
      for (int k = 0; k < opts.connectivity; ++k) {
        const int nc = c + dc8[k], nr = r + dr8[k];
        if (nc < 0 || nr < 0 || nc >= g.cols || nr >= g.rows) continue;
        const size_t j = static_cast<size_t>(nr) * g.cols + nc;
        if (comp[j] < 0 && g.labels[j] == label) {
          comp[j] = id;
          stack.push_back(j);
        }
      }
    }
    ch.centroid_col = sc / ch.area;
    ch.centroid_row = sr / ch.area;
    chunks.push_back(ch);
    first.push_back(static_cast<int32_t>(start));
  }
  // Drop small blobs, sort by (percept, first window), renumber.
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(chunks.size()); ++i)
    if (chunks[i].area >= opts.min_blob_size) order.push_back(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return chunks[a].percept != chunks[b].percept ? chunks[a].percept < chunks[b].percept : first[a] < first[b];
  });
  std::vector<int32_t> remap(chunks.size(), -1);
  std::vector<Chunk> out;
  for (int i : order) {
    const Chunk& c = chunks[i];
    if (opts.merge_percepts && !out.empty() && out.back().percept == c.percept) {
      Chunk& m = out.back();
      const double a = m.area, b = c.area;
      m.centroid_col = (m.centroid_col * a + c.centroid_col * b) / (a + b);
      m.centroid_row = (m.centroid_row * a + c.centroid_row * b) / (a + b);
      m.area += c.area;
      m.col0 = std::min(m.col0, c.col0), m.col1 = std::max(m.col1, c.col1);
      m.row0 = std::min(m.row0, c.row0), m.row1 = std::max(m.row1, c.row1);
      remap[i] = m.blob;
      continue;
    }
    remap[i] = static_cast<int32_t>(out.size());
    out.push_back(c);
    out.back().blob = remap[i];
  }
  if (blob_ids) {
    blob_ids->assign(n, -1);
    for (size_t i = 0; i < n; ++i)
      if (comp[i] >= 0) (*blob_ids)[i] = remap[comp[i]];
  }
  return out;
}

void keep_top_chunks(std::vector<Chunk>& chunks, const std::vector<double>& score, int k,
                     std::vector<int32_t>* blob_ids) {
  if (score.size() != chunks.size()) throw util::Error("keep_top_chunks: one score per chunk is needed");
  if (k <= 0 || static_cast<size_t>(k) >= chunks.size()) return;
  std::vector<size_t> order(chunks.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return score[a] > score[b]; });
  std::vector<char> keep(chunks.size(), 0);
  for (int i = 0; i < k; ++i) keep[order[static_cast<size_t>(i)]] = 1;
  std::vector<int32_t> new_id(chunks.size(), -1);
  std::vector<Chunk> kept;
  for (size_t i = 0; i < chunks.size(); ++i)
    if (keep[i]) {
      new_id[i] = static_cast<int32_t>(kept.size());
      kept.push_back(chunks[i]);
      kept.back().blob = new_id[i];
    }
  if (blob_ids)
    for (auto& b : *blob_ids)
      if (b >= 0) b = static_cast<size_t>(b) < new_id.size() ? new_id[static_cast<size_t>(b)] : -1;
  chunks = std::move(kept);
}

}  // namespace wmscene::scene
