// The loop query of the keyframe database, split from keyframe_database.cc (one purpose per
// file). Steps as in the relocalisation query, with the exclusion set and the minimum score.
#include "rdh/place/keyframe_database.h"

#include "candidate_groups.h"

namespace rdh::place {

std::vector<PlaceCandidate> KeyframeDatabase::loop_candidates(
    const BowVector& bow, const std::set<KeyframeId>& exclude, double min_score,
    const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles) const {
  std::map<KeyframeId, double> scores;
  for (KeyframeId kf : detail::keyframes_sharing_words(bow, inverted_, exclude)) {
    const double s = l1_score(bow, bows_.at(kf));
    if (s >= min_score) scores[kf] = s;
  }
  return detail::group_by_covisibility(scores, covisibles);
}

}  // namespace rdh::place
