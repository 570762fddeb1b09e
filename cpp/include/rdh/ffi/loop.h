// Bridge adapter of loop closing: its settings and events on the SLAM system, and derivative
// and fit checks of its building blocks (the pose-graph cost, the 3D-3D RANSAC).
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

class SlamSystem;
struct LoopClosingSettings;
struct LoopEventInfo;
struct LoopCounters;
struct PoseVector;
struct PinholeParams;
struct Vec3;
struct PoseGraphJacobianCheck;
struct RigidFitResult;

/// Configure loop closing (before the first frame); throws for bad values or when too late.
void configure_loop_closing(SlamSystem& system, const LoopClosingSettings& settings);
/// The loops closed so far.
rust::Vec<LoopEventInfo> loop_events(const SlamSystem& system);
/// Loop closing counters.
LoopCounters loop_counters(const SlamSystem& system);

/// AutoDiff against central differences for the relative-pose cost of the pose graph.
PoseGraphJacobianCheck check_pose_graph_jacobian(const PoseVector& pose_i, const PoseVector& pose_j,
                                                 const PoseVector& measured_i_from_j,
                                                 double weight);

/// SE(3) RANSAC of the loop transform on camera-frame points and their world matches.
RigidFitResult fit_loop_transform(rust::Slice<const Vec3> in_camera,
                                  rust::Slice<const Vec3> in_world, const PinholeParams& camera,
                                  double bf);

}  // namespace rdh::ffi
