// Bridge adapter of the optimisation module: converts the shared structs of src/ffi.rs (only
// declared here) to rdh::optim types, runs the pose optimiser or a derivative check, and
// converts back.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct PinholeParams;
struct PoseObservation;
struct PoseVector;
struct PoseOptimSettings;
struct PoseResult;
struct JacobianCheck;

/// Pose-only optimisation (see rdh::optim::optimize_pose).
PoseResult optimize_pose(rust::Slice<const PoseObservation> observations,
                         const PinholeParams& camera, const PoseVector& initial,
                         const PoseOptimSettings& settings);

/// AutoDiff against central differences for the cost of `observation` at `pose` (the stereo
/// cost when it is stereo, with `bf`).
JacobianCheck check_reprojection_jacobian(const PoseObservation& observation,
                                          const PinholeParams& camera, double bf,
                                          const PoseVector& pose);

}  // namespace rdh::ffi
