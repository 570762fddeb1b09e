// The loop query of the keyframe database, split from keyframe_database.cc (one purpose per
// file). Steps as in the relocalisation query, with the exclusion set and the minimum score.
#include "rdh/place/keyframe_database.h"

#include <algorithm>

namespace rdh::place {
namespace {

constexpr double kMinCommonWordsRatio = 0.8;
constexpr double kMinGroupScoreRatio = 0.75;

}  // namespace

std::vector<PlaceCandidate> KeyframeDatabase::loop_candidates(
    const BowVector& bow, const std::set<KeyframeId>& exclude, double min_score,
    const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles) const {
  std::map<KeyframeId, int> common;
  for (const auto& [w, v] : bow) {
    const auto list = inverted_.find(w);
    if (list == inverted_.end()) continue;
    for (KeyframeId kf : list->second) {
      if (exclude.count(kf) == 0) ++common[kf];
    }
  }
  if (common.empty()) return {};
  int max_common = 0;
  for (const auto& [kf, n] : common) max_common = std::max(max_common, n);
  const double min_common = kMinCommonWordsRatio * max_common;

  std::map<KeyframeId, double> scores;
  for (const auto& [kf, n] : common) {
    if (n <= min_common && n != max_common) continue;
    const double s = l1_score(bow, bows_.at(kf));
    if (s >= min_score) scores[kf] = s;
  }
  if (scores.empty()) return {};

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

}  // namespace rdh::place
