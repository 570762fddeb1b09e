// Map keyframes as parts of a bundle-adjustment problem (rdh::optim's plain structs): the one
// conversion local BA (local mapping) and global BA (loop closing) both build their problems
// from, so the two weigh and place an observation the same way.
#pragma once

#include "rdh/map/map.h"
#include "rdh/optim/bundle_adjustment.h"

#include <cstddef>

namespace rdh::map {

/// The keyframe's pose as a BA pose, held fixed when `fixed`.
optim::BaPose ba_pose(const KeyFrame& keyframe, bool fixed);

/// The keyframe's keypoint `index` as an observation of BA point `point` from BA pose `pose`:
/// its pixel, its pyramid level's scale as sigma, and its right-image coordinate when it has
/// one (then it is a stereo observation).
optim::BaObservation ba_observation(const KeyFrame& keyframe, std::size_t index, std::size_t pose,
                                    std::size_t point);

}  // namespace rdh::map
