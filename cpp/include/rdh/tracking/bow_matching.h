// BoW-guided matching (ORB-SLAM2's SearchByBoW design, our code): a keyframe's map points are
// matched to a frame's keypoints only within the same vocabulary node of the direct index, so
// each descriptor is compared with a few dozen instead of all; nearest with the ratio test and
// a Hamming limit, then orientation consistency.
#pragma once

#include "rdh/map/map.h"
#include "rdh/place/bow.h"
#include "rdh/tracking/frame.h"

namespace rdh::tracking {

/// Match the map points of `keyframe` into `current` (free keypoints only) through the two
/// direct indices (`frame_features` is the current frame's, `keyframe.bow_features` the
/// keyframe's, both at the same level). Returns matches made.
int match_by_bow(Frame& current, const place::FeatureVector& frame_features,
                 const map::KeyFrame& keyframe, const map::Map& map, float ratio,
                 bool check_orientation);

}  // namespace rdh::tracking
