// The steps the relocalisation and the loop queries of the keyframe database share (see
// rdh/place/keyframe_database.h): which keyframes share enough words with the query, and how
// the scored ones are grouped by covisibility. Private to cpp/src/place.
#pragma once

#include "rdh/place/keyframe_database.h"

#include <functional>
#include <map>
#include <set>
#include <vector>

namespace rdh::place::detail {

/// Keyframes of `inverted` not in `exclude` that share more than 0.8 x the largest count of
/// words with `bow` (or the largest count itself), by increasing id.
std::vector<KeyframeId> keyframes_sharing_words(
    const BowVector& bow, const std::map<WordId, std::set<KeyframeId>>& inverted,
    const std::set<KeyframeId>& exclude);

/// Each scored keyframe's score accumulated over its covisible keyframes that were scored too,
/// the group represented by its best-scoring member; groups of at least 0.75 x the best
/// accumulated score, best first (ties by keyframe id).
std::vector<PlaceCandidate> group_by_covisibility(
    const std::map<KeyframeId, double>& scores,
    const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles);

}  // namespace rdh::place::detail
