// Feature matching for tracking and mapping (ORB-SLAM2's ORBmatcher design, our code): map
// points projected into a frame and matched to the keypoints near the projection at the
// predicted pyramid level, with orientation consistency (a histogram of the rotation between
// matched keypoints keeps the three dominant bins) and the paper's brute-force option.
#pragma once

#include "rdh/map/map.h"
#include "rdh/tracking/frame.h"

#include <cstddef>
#include <vector>

namespace rdh::tracking {

/// Hamming thresholds (of 256 bits).
constexpr int kMatchHigh = 100;
constexpr int kMatchLow = 50;

/// Match the last frame's map points into `current` (its pose predicted). Radius `radius_px`
/// times the keypoint's scale, levels within one of the last keypoint's. Returns new matches.
int match_last_frame(Frame& current, const Frame& last, const map::Map& map, double radius_px,
                     bool check_orientation);

/// Match the given local map points into `current` (at its pose); points already matched in
/// `current` must be skipped by the caller (marked with last_frame_seen). Returns new matches.
/// Updates each point's `visible` count for points in the view.
int match_local_points(Frame& current, const std::vector<map::Id>& points, map::Map& map,
                       double radius_px, float ratio);

/// Brute-force Hamming matching of a keyframe's map points against `current` with a ratio test,
/// optionally the paper's rejection of matches above twice the minimum distance, and
/// orientation consistency. Returns matches made.
int match_keyframe_brute_force(Frame& current, const map::KeyFrame& keyframe, float ratio,
                               bool min_distance_rejection, bool check_orientation);

/// Project `points` into `keyframe` and fuse: a keypoint without a point gets the observation;
/// a keypoint with another point keeps the one with more observations (the other is replaced).
/// Returns fused count.
int fuse_points(map::Map& map, map::Id keyframe, const std::vector<map::Id>& points,
                double radius_px);

/// Rotation between two keypoint angles (radians), degrees in [0, 360).
float rotation_degrees(float from, float to);

/// Keep only matches whose keypoint rotation falls in the three most populated of 30 bins.
/// `rotations[i]` (degrees) and `keep[i]` per candidate match.
std::vector<bool> orientation_consistent(const std::vector<float>& rotations);

}  // namespace rdh::tracking
