// Settings of the SLAM core (tracking and local mapping). The bridge sets every value from
// Rust's SlamSettings (src/slam/system.rs), which holds the defaults (ORB-SLAM2's RGB-D ones);
// the zeros here only keep an unset struct defined.
#pragma once

#include "rdh/map/features.h"
#include "rdh/orb/types.h"

namespace rdh::slam {

/// How the stages share the caller's thread and the map (see rdh/slam/system.h).
enum class RunMode {
  /// Every stage on the caller's thread in a fixed order, nothing locked: a run is repeatable.
  Deterministic,
  /// Local mapping and loop closing on their own threads, the map behind one mutex.
  Threaded,
};

/// Everything the core needs to know.
struct SlamSettings {
  /// The (undistorted) SLAM camera, virtual baseline and accepted depth range.
  map::FeatureCamera camera;
  orb::OrbSettings orb;
  /// Points nearer than this are "close" (ORB-SLAM2's ThDepth x baseline), metres.
  double close_depth = 0.0;
  /// Depth-backed keypoints needed to initialise the map (and to start a new one).
  int min_init_points = 0;
  /// A lost tracker tries relocalisation for this many frames, then starts a new map from the
  /// next frame with enough depth-backed keypoints (0 = relocalise only, never a new map).
  int relocalisation_frames = 0;
  /// A keyframe is due after at most this many frames (ORB-SLAM2: the frame rate).
  int max_frames_between_keyframes = 0;
  /// ... and not before this many.
  int min_frames_between_keyframes = 0;
  /// Reference-keyframe tracking: brute-force ratio, and the paper's rejection of matches
  /// farther than twice the minimum distance.
  float brute_force_ratio = 0.0F;
  bool min_distance_rejection = false;
  /// Local mapping stages (for ablation).
  bool local_bundle_adjustment = false;
  bool keyframe_culling = false;
  bool triangulation = false;
  /// Pixels the thermal camera does not see come as 128 in the mask: their keypoints are
  /// used, but the points made from them wait for the geometric check (map.h) before they
  /// steer the pose or bundle adjustment. Off: any non-zero mask pixel is blocked.
  bool geometric_check = false;
  /// Local mapping runs synchronously (see mapping_delay_frames) and BA is single-threaded, so
  /// a run is repeatable.
  bool deterministic = false;
  /// In the deterministic mode local mapping takes a keyframe this many frames after it was
  /// made and counts as busy until then, as the threaded mode's does while it works; 0 = at
  /// once (it then never looks busy to the keyframe decision).
  int mapping_delay_frames = 0;
  /// Local bundle adjustment bounds: the keyframes that move (the new one and its strongest
  /// covisible ones) and the keyframes held fixed (of those outside the window that observe its
  /// points, the ones with the most such observations); 0 = no bound (ORB-SLAM2).
  int ba_window_keyframes = 0;
  int ba_fixed_keyframes = 0;

  RunMode run_mode() const { return deterministic ? RunMode::Deterministic : RunMode::Threaded; }
};

/// Throws std::invalid_argument naming the first bad value.
void validate(const SlamSettings& settings);

}  // namespace rdh::slam
