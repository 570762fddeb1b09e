// The values the tracker reports and reads, shared with Rust through the bridge (which checks
// at compile time that its declarations match these).
#pragma once

#include <cstdint>

namespace rdh::tracking {

/// Tracking states, as ORB-SLAM2 names them.
enum class TrackingState : std::uint8_t { NotInitialized, Ok, Lost };

/// The initial tracking that gave a frame its pose.
enum class TrackingMethod : std::uint8_t {
  None,
  MotionModel,
  ReferenceKeyframe,
  Initialisation,
  Relocalisation,
  NewMap,
  RejoinedMap,
};

/// Values of the feature mask handed to the tracker, one per pixel: the person mask's values
/// (rdh_mask's PERSON, UNKNOWN and STATIC), read as "no keypoints here", "keypoints whose
/// points are checked before they steer the pose" and "keypoints used".
enum class MaskValue : std::uint8_t { Static = 0, Unknown = 128, Person = 255 };

}  // namespace rdh::tracking
