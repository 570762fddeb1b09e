// Bridge adapter of the optimisation module: converts the shared structs of src/ffi.rs (only
// declared here) to rdh::optim types, runs the pose optimiser and converts back.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct PinholeParams;
struct PoseObservation;
struct PoseVector;
struct PoseOptimSettings;
struct PoseResult;

/// Pose-only optimisation (see rdh::optim::optimize_pose).
PoseResult optimize_pose(rust::Slice<const PoseObservation> observations,
                         const PinholeParams& camera, const PoseVector& initial,
                         const PoseOptimSettings& settings);

}  // namespace rdh::ffi
