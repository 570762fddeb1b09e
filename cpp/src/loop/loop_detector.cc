#include "rdh/loop/loop_detector.h"

#include <algorithm>

namespace rdh::loop {
namespace {

constexpr std::size_t kCovisiblesPerGroup = 10;

}  // namespace

std::vector<map::Id> LoopDetector::detect(const map::Map& map, map::Id keyframe) {
  const map::KeyFrame* kf = map.keyframe(keyframe);
  if (kf == nullptr || kf->bad || kf->bow.empty()) return {};
  const std::vector<map::Id> covisible = map.best_covisibles(keyframe, 0);
  double min_score = 1.0;
  for (map::Id id : covisible) {
    const map::KeyFrame* c = map.keyframe(id);
    if (c == nullptr || c->bow.empty()) continue;
    min_score = std::min(min_score, place::l1_score(kf->bow, c->bow));
  }
  if (covisible.empty()) min_score = 0.0;
  std::set<map::Id> exclude(covisible.begin(), covisible.end());
  exclude.insert(keyframe);
  for (const auto& [id, other] : map.keyframes()) {
    if (other.bad) exclude.insert(id);
  }
  const auto candidates = map.database().loop_candidates(
      kf->bow, exclude, min_score,
      [&map](place::KeyframeId id) { return map.best_covisibles(id, kCovisiblesPerGroup); });
  if (candidates.empty()) {
    groups_.clear();
    return {};
  }
  std::vector<Group> next;
  std::vector<bool> continued(groups_.size(), false);
  std::vector<map::Id> enough;
  for (const auto& c : candidates) {
    Group group;
    group.keyframes.insert(c.keyframe);
    for (map::Id id : map.best_covisibles(c.keyframe, 0)) group.keyframes.insert(id);
    bool consistent_with_any = false;
    bool enough_added = false;
    for (std::size_t g = 0; g < groups_.size(); ++g) {
      const auto& previous = groups_[g].keyframes;
      const bool shares = std::any_of(group.keyframes.begin(), group.keyframes.end(),
                                      [&previous](map::Id id) { return previous.count(id) != 0; });
      if (!shares) continue;
      consistent_with_any = true;
      const int consistency = groups_[g].consistency + 1;
      if (!continued[g]) {
        next.push_back({group.keyframes, consistency});
        continued[g] = true;
      }
      if (consistency >= min_consistency_ && !enough_added) {
        enough.push_back(c.keyframe);
        enough_added = true;
      }
    }
    if (!consistent_with_any) next.push_back({group.keyframes, 0});
  }
  groups_ = std::move(next);
  return enough;
}

}  // namespace rdh::loop
