#include "rdh/loop/loop_detector.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace rdh::loop {
namespace {

constexpr std::size_t kCovisiblesPerGroup = 10;

bool tracing() { return loop_trace_enabled(); }

void trace(const map::Map& map, map::Id keyframe, const std::set<map::Id>& exclude,
           double min_score, std::size_t covisibles) {
  const map::KeyFrame* kf = map.keyframe(keyframe);
  // The three best-scoring keyframes outside the exclusion set, whatever the bar.
  std::vector<std::pair<double, map::Id>> best;
  for (const auto& [id, other] : map.keyframes()) {
    if (exclude.count(id) != 0 || other.bow.empty()) continue;
    best.emplace_back(place::l1_score(kf->bow, other.bow), id);
  }
  std::sort(best.rbegin(), best.rend());
  std::fprintf(stderr, "loop-trace kf %ld frame %ld covisibles %zu min_score %.4f best:", keyframe,
               kf->frame_index, covisibles, min_score);
  for (std::size_t i = 0; i < best.size() && i < 3; ++i) {
    std::fprintf(stderr, " kf %ld (frame %ld) %.4f", best[i].second,
                 map.keyframe(best[i].second)->frame_index, best[i].first);
  }
  std::fprintf(stderr, "\n");
}

}  // namespace

bool loop_trace_enabled() {
  static const bool on = [] {
    const char* v = std::getenv("RDH_LOOP_TRACE");
    return v != nullptr && v[0] != '\0' && v[0] != '0';
  }();
  return on;
}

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
  if (tracing()) trace(map, keyframe, exclude, min_score, covisible.size());
  const auto candidates = map.database().loop_candidates(
      kf->bow, exclude, min_score,
      [&map](place::KeyframeId id) { return map.best_covisibles(id, kCovisiblesPerGroup); });
  if (tracing()) {
    for (const auto& c : candidates) {
      std::fprintf(stderr, "loop-trace   candidate kf %ld (frame %ld) score %.4f group %.4f\n",
                   c.keyframe, map.keyframe(c.keyframe)->frame_index, c.score, c.group_score);
    }
  }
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
  if (tracing()) {
    std::fprintf(stderr, "loop-trace   groups:");
    for (const auto& g : groups_) {
      std::fprintf(stderr, " [%zu kfs, consistency %d]", g.keyframes.size(), g.consistency);
    }
    std::fprintf(stderr, " enough %zu\n", enough.size());
  }
  return enough;
}

}  // namespace rdh::loop
