// Loop candidates with covisibility consistency (ORB-SLAM2's DetectLoop design, our code).
// For a new keyframe: its lowest BoW score against its covisible keyframes is the bar a loop
// candidate must clear; the keyframe database proposes keyframes not covisible with it
// (src/place/loop_candidates.cc). Each candidate with its covisible keyframes forms a group; a
// group that shares a keyframe with a group of the previous keyframe continues that group's
// run of consecutive keyframes. A candidate whose run reaches `min_consistency` is returned:
// the place was recognised by several keyframes in a row, so a single similar-looking view
// does not close a loop.
#pragma once

#include "rdh/map/map.h"

#include <set>
#include <vector>

namespace rdh::loop {

/// Whether RDH_LOOP_TRACE is set (not empty, not 0): the detector and the loop transform then
/// write one stderr line per keyframe and per candidate (diagnosis of loops not found).
bool loop_trace_enabled();

/// The detector's memory of the previous keyframe's candidate groups.
class LoopDetector {
 public:
  explicit LoopDetector(int min_consistency) : min_consistency_(min_consistency) {}

  /// Consistent candidates of `keyframe`, best first (empty when none).
  std::vector<map::Id> detect(const map::Map& map, map::Id keyframe);
  /// Forget the groups (after a loop is closed).
  void reset() { groups_.clear(); }

 private:
  struct Group {
    std::set<map::Id> keyframes;
    int consistency = 0;
  };
  int min_consistency_;
  std::vector<Group> groups_;
};

}  // namespace rdh::loop
