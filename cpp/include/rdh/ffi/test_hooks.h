// Bridge adapters of the SLAM core's building blocks, called one at a time by tests (cargo
// feature `test-hooks`; the files in cpp/src/ffi/test_hooks/ are compiled only with it): the
// Ceres costs' AutoDiff Jacobians against central differences, the loop transform's 3D-3D
// RANSAC, and local mapping's triangulation between two keyframes.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct PinholeParams;
struct PoseObservation;
struct PoseVector;
struct Vec3;
struct SlamSettings;
struct JacobianCheck;
struct BaJacobianCheck;
struct PoseGraphJacobianCheck;
struct RigidFitResult;
struct TriangulationView;
struct TriangulationOutcome;

/// AutoDiff against central differences for the pose-only cost of `observation` at `pose` (the
/// stereo cost when it is stereo, with `bf` and `disparity_weight`).
JacobianCheck check_reprojection_jacobian(const PoseObservation& observation,
                                          const PinholeParams& camera, double bf,
                                          double disparity_weight, const PoseVector& pose);

/// AutoDiff against central differences for the BA cost of `observation` (the stereo cost when
/// it is stereo, with `bf` and `disparity_weight`) at pose `pose` and point
/// `observation.point_in_world`, per block.
BaJacobianCheck check_ba_jacobian(const PoseObservation& observation, const PinholeParams& camera,
                                  double bf, double disparity_weight, const PoseVector& pose);

/// AutoDiff against central differences for the relative-pose cost of the pose graph.
PoseGraphJacobianCheck check_pose_graph_jacobian(const PoseVector& pose_i, const PoseVector& pose_j,
                                                 const PoseVector& measured_i_from_j,
                                                 double weight);

/// SE(3) RANSAC of the loop transform on camera-frame points and their world matches.
RigidFitResult fit_loop_transform(rust::Slice<const Vec3> in_camera,
                                  rust::Slice<const Vec3> in_world, const PinholeParams& camera,
                                  double bf);

/// Two keyframes in an empty map, then rdh::mapping::triangulate_pair from `a` to `b`.
/// Throws std::invalid_argument for bad settings, a keypoint level outside the pyramid, or
/// descriptor / depth buffers that do not match the keypoint count.
TriangulationOutcome triangulate_keyframe_pair(const SlamSettings& settings,
                                               const TriangulationView& a,
                                               const TriangulationView& b);

}  // namespace rdh::ffi
