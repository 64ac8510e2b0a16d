#include "percepts/cooccur.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include "util/error.hpp"
#include "util/union_find.hpp"

namespace wmscene::percepts {

void GroupOptions::Check() const {
  util::require(min_share >= 0.0 && min_share <= 1.0, "--landmark-share", "must be 0 (off) or in (0, 1]");
  util::require(radius > 0.0 && std::isfinite(radius), "--landmark-radius", "must be a positive share of the diagonal");
  util::require(min_frames >= 1, "landmarks.min_frames", "must be at least 1");
}

std::vector<int> cooccurrence_groups(const std::vector<int>& labels, const std::vector<int32_t>& frame_of,
                                     const std::vector<float>& xy, const std::vector<double>& diagonal, int percepts,
                                     const GroupOptions& options) {
  options.Check();
  util::require(options.enabled(), "cooccurrence_groups", "needs --landmark-share above 0");
  const size_t n = labels.size();
  util::require(frame_of.size() == n, "cooccurrence_groups", "needs one frame per row");
  util::require(xy.size() == 2 * n, "cooccurrence_groups", "needs one x, y pair per row");
  util::require(percepts >= 0, "cooccurrence_groups", "needs a percept count >= 0");
  const size_t P = static_cast<size_t>(percepts), F = diagonal.size();
  for (double d : diagonal)
    util::require(d > 0.0 && std::isfinite(d), "cooccurrence_groups", "a frame's diagonal must be positive");
  for (size_t r = 0; r < n; ++r) {
    util::require(labels[r] >= 0 && labels[r] <= percepts, "cooccurrence_groups", "a label out of range");
    util::require(frame_of[r] >= 0 && static_cast<size_t>(frame_of[r]) < F, "cooccurrence_groups",
                  "a frame out of range");
  }
  // Per frame, per percept present: the centroid of its keypoints.
  struct Present {
    int32_t percept;
    double x, y, count;
  };
  std::vector<std::vector<Present>> in_frame(F);
  {
    std::vector<std::unordered_map<int32_t, size_t>> at(F);
    for (size_t r = 0; r < n; ++r) {
      if (labels[r] == 0) continue;
      const size_t f = static_cast<size_t>(frame_of[r]);
      auto [it, fresh] = at[f].emplace(labels[r], in_frame[f].size());
      if (fresh) in_frame[f].push_back({labels[r], 0.0, 0.0, 0.0});
      Present& p = in_frame[f][it->second];
      p.x += xy[2 * r], p.y += xy[2 * r + 1], p.count += 1.0;
    }
  }
  std::vector<uint32_t> frames(P + 1, 0);  // n_a
  for (auto& ps : in_frame) {
    for (auto& p : ps) p.x /= p.count, p.y /= p.count, ++frames[static_cast<size_t>(p.percept)];
    std::sort(ps.begin(), ps.end(), [](const Present& a, const Present& b) { return a.percept < b.percept; });
  }
  // A pair seen together in n_ab frames has a share n_ab / (n_a + n_b - n_ab) of at most
  // min(n_a, n_b) / max(n_a, n_b), so a pair whose frame counts are further apart than the
  // share allows, or whose rarer percept is in fewer frames than min_frames, cannot qualify and
  // is not counted. The others are counted as sorted keys a * (P + 1) + b (a < b), one per frame
  // that sees them together (8 bytes an occurrence).
  auto may_qualify = [&](uint32_t a, uint32_t b) {
    const double lo = std::min(frames[a], frames[b]), hi = std::max(frames[a], frames[b]);
    return lo >= double(options.min_frames) && lo / hi + 1e-12 >= options.min_share;
  };
  std::vector<uint64_t> seen;  // one key a frame that sees the pair together
  for (size_t f = 0; f < F; ++f) {
    const auto& ps = in_frame[f];
    const double near = options.radius * diagonal[f], near2 = near * near;
    for (size_t i = 0; i < ps.size(); ++i)
      for (size_t j = i + 1; j < ps.size(); ++j) {
        const uint32_t a = static_cast<uint32_t>(ps[i].percept), b = static_cast<uint32_t>(ps[j].percept);
        if (!may_qualify(a, b)) continue;
        const double dx = ps[i].x - ps[j].x, dy = ps[i].y - ps[j].y;
        if (dx * dx + dy * dy <= near2) seen.push_back(uint64_t(a) * (P + 1) + uint64_t(b));
      }
  }
  std::sort(seen.begin(), seen.end());
  // The pairs that qualify, strongest first (share, then the smaller percept, then the other).
  struct Pair {
    double share;
    uint32_t a, b;
  };
  std::vector<Pair> pairs;
  std::unordered_set<uint64_t> qualifies;
  for (size_t i = 0; i < seen.size();) {
    size_t j = i;
    while (j < seen.size() && seen[j] == seen[i]) ++j;
    const uint64_t key = seen[i], nab = j - i;
    i = j;
    if (static_cast<int64_t>(nab) < options.min_frames) continue;
    const uint32_t a = static_cast<uint32_t>(key / (P + 1)), b = static_cast<uint32_t>(key % (P + 1));
    const double share = double(nab) / double(frames[a] + frames[b] - nab);
    if (share + 1e-12 < options.min_share) continue;
    pairs.push_back({share, a, b});
    qualifies.insert(key);
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& x, const Pair& y) {
    if (x.share != y.share) return x.share > y.share;
    if (x.a != y.a) return x.a < y.a;
    return x.b < y.b;
  });
  // Complete linkage: two groups join only when every pair across them qualifies, so a chain of
  // overlapping views does not become one group.
  util::UnionFind uf(P + 1);
  std::vector<std::vector<uint32_t>> members(P + 1);
  for (size_t p = 0; p <= P; ++p) members[p] = {static_cast<uint32_t>(p)};
  for (const Pair& pr : pairs) {
    uint32_t ra = uf.find(pr.a), rb = uf.find(pr.b);
    if (ra == rb) continue;
    bool all = true;
    for (size_t i = 0; all && i < members[ra].size(); ++i)
      for (uint32_t y : members[rb]) {
        const uint32_t x = members[ra][i];
        if (qualifies.count(uint64_t(std::min(x, y)) * (P + 1) + uint64_t(std::max(x, y))) == 0) {
          all = false;
          break;
        }
      }
    if (!all) continue;
    if (ra > rb) std::swap(ra, rb);
    uf.parent[rb] = ra;
    members[ra].insert(members[ra].end(), members[rb].begin(), members[rb].end());
    members[rb].clear();
  }
  std::vector<int> group(P, 0), of_root(P + 1, 0);
  int groups = 0;
  for (size_t p = 1; p <= P; ++p) {
    const uint32_t root = uf.find(static_cast<uint32_t>(p));
    if (of_root[root] == 0) of_root[root] = ++groups;
    group[p - 1] = of_root[root];
  }
  return group;
}

void apply_groups(Clustering& cl, const std::vector<int>& group) {
  const size_t P = static_cast<size_t>(cl.clusters);
  util::require(cl.core_scale.size() == P && cl.core_size.size() == P && cl.birth.size() == P, "--landmark-share",
                "needs the condensed cut's cores");
  util::require(group.size() == P, "apply_groups", "needs one group per percept");
  const int groups = group.empty() ? 0 : *std::max_element(group.begin(), group.end());
  for (int g : group) util::require(g >= 1 && g <= groups, "apply_groups", "a group out of range");
  std::vector<double> scale(static_cast<size_t>(groups), std::numeric_limits<double>::infinity());
  std::vector<double> birth(static_cast<size_t>(groups), 0.0);
  std::vector<size_t> size(static_cast<size_t>(groups), 0);
  for (size_t p = 0; p < P; ++p) {
    const size_t g = static_cast<size_t>(group[p] - 1);
    scale[g] = std::min(scale[g], cl.core_scale[p]);
    birth[g] = std::max(birth[g], cl.birth[p]);
    size[g] += cl.core_size[p];
  }
  for (int& l : cl.labels) l = l > 0 ? group[static_cast<size_t>(l - 1)] : 0;
  cl.clusters = groups;
  cl.core_scale = std::move(scale);
  cl.core_size = std::move(size);
  cl.birth = std::move(birth);
}

}  // namespace wmscene::percepts
