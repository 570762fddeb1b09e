#include "candidate_groups.h"

#include <algorithm>

namespace rdh::place::detail {
namespace {

// ORB-SLAM2's thresholds: shared words relative to the most sharing keyframe, and the group
// score relative to the best group.
constexpr double kMinCommonWordsRatio = 0.8;
constexpr double kMinGroupScoreRatio = 0.75;

}  // namespace

std::vector<KeyframeId> keyframes_sharing_words(
    const BowVector& bow, const std::map<WordId, std::set<KeyframeId>>& inverted,
    const std::set<KeyframeId>& exclude) {
  std::map<KeyframeId, int> common;
  for (const auto& [w, v] : bow) {
    const auto list = inverted.find(w);
    if (list == inverted.end()) continue;
    for (KeyframeId kf : list->second) {
      if (exclude.count(kf) == 0) ++common[kf];
    }
  }
  int max_common = 0;
  for (const auto& [kf, n] : common) max_common = std::max(max_common, n);
  const double min_common = kMinCommonWordsRatio * max_common;
  std::vector<KeyframeId> out;
  for (const auto& [kf, n] : common) {
    if (n > min_common || n == max_common) out.push_back(kf);
  }
  return out;
}

std::vector<PlaceCandidate> group_by_covisibility(
    const std::map<KeyframeId, double>& scores,
    const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles) {
  std::map<KeyframeId, PlaceCandidate> groups;
  double best_group = 0.0;
  for (const auto& [kf, score] : scores) {
    PlaceCandidate c{kf, score, score};
    for (KeyframeId n : covisibles(kf)) {
      const auto s = scores.find(n);
      if (s == scores.end()) continue;
      c.group_score += s->second;
      if (s->second > c.score) {
        c.keyframe = n;
        c.score = s->second;
      }
    }
    best_group = std::max(best_group, c.group_score);
    // Several groups may share a best member: keep its highest group score.
    auto [it, inserted] = groups.emplace(c.keyframe, c);
    if (!inserted && c.group_score > it->second.group_score) it->second = c;
  }
  std::vector<PlaceCandidate> out;
  for (const auto& [kf, c] : groups) {
    if (c.group_score >= kMinGroupScoreRatio * best_group) out.push_back(c);
  }
  std::stable_sort(out.begin(), out.end(), [](const PlaceCandidate& a, const PlaceCandidate& b) {
    return a.group_score > b.group_score;
  });
  return out;
}

}  // namespace rdh::place::detail
