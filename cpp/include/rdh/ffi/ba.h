// Bridge adapter of bundle adjustment: converts the shared structs of src/ffi.rs (only declared
// here) to rdh::optim types, runs the adjustment or a derivative check of its two-block costs,
// and converts back.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct BaPose;
struct Vec3;
struct BaObservation;
struct PinholeParams;
struct BaSettings;
struct BaResult;
struct PoseObservation;
struct PoseVector;
struct BaJacobianCheck;

/// Bundle adjustment (see rdh::optim::bundle_adjust).
BaResult bundle_adjust(rust::Slice<const BaPose> poses, rust::Slice<const Vec3> points_in_world,
                       rust::Slice<const BaObservation> observations, const PinholeParams& camera,
                       const BaSettings& settings);

/// AutoDiff against central differences for the BA cost of `observation` (the stereo cost when
/// it is stereo, with `bf`) at pose `pose` and point `observation.point_in_world`, per block.
BaJacobianCheck check_ba_jacobian(const PoseObservation& observation, const PinholeParams& camera,
                                  double bf, const PoseVector& pose);

}  // namespace rdh::ffi
