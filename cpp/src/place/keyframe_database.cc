#include "rdh/place/keyframe_database.h"

#include "candidate_groups.h"

namespace rdh::place {

void KeyframeDatabase::add(KeyframeId keyframe, const BowVector& bow) {
  erase(keyframe);
  for (const auto& [w, v] : bow) inverted_[w].insert(keyframe);
  bows_[keyframe] = bow;
}

void KeyframeDatabase::erase(KeyframeId keyframe) {
  const auto it = bows_.find(keyframe);
  if (it == bows_.end()) return;
  for (const auto& [w, v] : it->second) {
    const auto list = inverted_.find(w);
    if (list == inverted_.end()) continue;
    list->second.erase(keyframe);
    if (list->second.empty()) inverted_.erase(list);
  }
  bows_.erase(it);
}

void KeyframeDatabase::clear() {
  inverted_.clear();
  bows_.clear();
}

std::vector<PlaceCandidate> KeyframeDatabase::relocalisation_candidates(
    const BowVector& bow, const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles,
    const std::set<KeyframeId>& exclude) const {
  std::map<KeyframeId, double> scores;
  for (KeyframeId kf : detail::keyframes_sharing_words(bow, inverted_, exclude)) {
    scores[kf] = l1_score(bow, bows_.at(kf));
  }
  return detail::group_by_covisibility(scores, covisibles);
}

}  // namespace rdh::place
