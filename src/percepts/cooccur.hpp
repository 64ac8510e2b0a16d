// Landmark groups of keypoint percepts (issue 12, "doors and posters percepts of their own").
// A keypoint percept is a few corners of one surface; a landmark is many such corners, seen
// together, near each other in the image, in the frames that show it. Two percepts are seen
// together in a training frame when both are present and their keypoints' centroids lie within
// `radius` x the frame's diagonal; their affinity is the Jaccard share of the frames of either
// in which they are seen together:
//
//   s(a, b) = n_ab / (n_a + n_b - n_ab),  n_a = frames where a is present.
//
// Two percepts qualify as a pair when s >= min_share and n_ab >= min_frames. The groups are
// made by complete linkage over the qualifying pairs, strongest first (share, then the
// percepts' ids): two groups join only when every pair across them qualifies. Single linkage
// (the components of the pairs) chains the overlapping views of a walk into one group that
// holds most of the building (measured, docs/results/percepts.md twenty-sixth round).
// Deterministic (no thread, no hash order in the result).
#pragma once
#include <cstdint>
#include <vector>

#include "percepts/cluster.hpp"

namespace wmscene::percepts {

struct GroupOptions {
  double min_share = 0.0;  // 0: off (no groups); else in (0, 1], the least Jaccard share of frames seen together
  double radius = 0.25;    // > 0: near, as a share of the frame's diagonal
  int min_frames = 2;      // >= 1: the fewest frames seen together
  bool enabled() const { return min_share > 0.0; }
  // Throws InputError naming the field.
  void Check() const;
};

// Per percept p (index p - 1, p = 1..percepts): its group 1..G, numbered in the order of each
// group's smallest percept. labels: per row 0 (unassigned) or 1..percepts; frame_of: per row the
// training frame (>= 0); xy: per row x, y in pixels; diagonal: per frame its diagonal in pixels.
// InputError on sizes that do not match, a label or frame out of range, or options off.
std::vector<int> cooccurrence_groups(const std::vector<int>& labels, const std::vector<int32_t>& frame_of,
                                     const std::vector<float>& xy, const std::vector<double>& diagonal, int percepts,
                                     const GroupOptions& options);

// The clustering with each percept replaced by its group (group: per percept, 1..G, as
// cooccurrence_groups gives it): rows take their percept's group, a group's core size is the sum
// of its cores', its core scale (hence its reach) the narrowest of its cores', its birth the
// latest. InputError when the clustering has no cores (per-percept vectors of another size) or
// group does not have one entry per percept.
void apply_groups(Clustering& clustering, const std::vector<int>& group);

}  // namespace wmscene::percepts
