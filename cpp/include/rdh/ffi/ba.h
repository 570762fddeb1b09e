// Bridge adapter of bundle adjustment: converts the shared structs of src/ffi.rs (only declared
// here) to rdh::optim types, runs the adjustment and converts back.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct BaPose;
struct Vec3;
struct BaObservation;
struct PinholeParams;
struct BaSettings;
struct BaResult;

/// Bundle adjustment (see rdh::optim::bundle_adjust).
BaResult bundle_adjust(rust::Slice<const BaPose> poses, rust::Slice<const Vec3> points_in_world,
                       rust::Slice<const BaObservation> observations, const PinholeParams& camera,
                       const BaSettings& settings);

}  // namespace rdh::ffi
