// Global bundle adjustment after a loop (ORB-SLAM2's RunGlobalBundleAdjustment design, our
// code), in three steps so the solve can run without the map mutex: gather a copy of every good
// keyframe, point and observation; solve it with rdh::optim::bundle_adjust (the first keyframe
// fixed, one robust round of 10 iterations as ORB-SLAM2 does, interruptible); apply the result:
// keyframes and points of the copy take their optimised values, keyframes made since follow
// their spanning-tree parent's correction and points made since their reference keyframe's.
#pragma once

#include "rdh/map/map.h"
#include "rdh/optim/bundle_adjustment.h"
#include "rdh/slam/settings.h"

#include <atomic>
#include <vector>

namespace rdh::loop {

/// The copied problem.
struct GlobalBaProblem {
  std::vector<map::Id> keyframes;
  std::vector<optim::BaPose> poses;
  std::vector<map::Id> points;
  std::vector<Eigen::Vector3d> positions;
  std::vector<optim::BaObservation> observations;
};

/// Copy the map's good keyframes, points and observations (map mutex held).
GlobalBaProblem gather_global_ba(const map::Map& map);

/// Solve; `abort` (may be null) stops Ceres between iterations. Throws like bundle_adjust.
optim::BaResult solve_global_ba(const GlobalBaProblem& problem, const slam::SlamSettings& settings,
                                const std::atomic<bool>* abort);

/// Write the result into the map (map mutex held).
void apply_global_ba(map::Map& map, const GlobalBaProblem& problem, const optim::BaResult& result);

}  // namespace rdh::loop
