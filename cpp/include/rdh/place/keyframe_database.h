// The keyframe database for place recognition (ORB-SLAM2's KeyFrameDatabase design, our code):
// an inverted index word -> keyframes containing it, and the relocalisation query.
//
// Query (relocalisation candidates of a frame with BoW vector v):
//  1. every keyframe sharing a word with v, with the count of shared words;
//  2. only those sharing more than 0.8 x the largest count are scored (L1 score with v);
//  3. each scored keyframe's score is accumulated over its (up to 10) best covisible
//     keyframes that were scored too, the group represented by its best-scoring member;
//  4. groups scoring at least 0.75 x the best accumulated score are returned, best first
//     (ties by keyframe id, so a run is repeatable).
// The database keeps its own copy of each keyframe's BoW vector, so it needs no access to the
// map except the covisibility callback of the query.
#pragma once

#include "rdh/place/bow.h"

#include <functional>
#include <map>
#include <set>
#include <vector>

namespace rdh::place {

/// Keyframe ids as the map numbers them.
using KeyframeId = long;

/// One relocalisation candidate.
struct PlaceCandidate {
  KeyframeId keyframe = -1;
  /// Its own L1 score against the query.
  double score = 0.0;
  /// The accumulated score of its covisibility group.
  double group_score = 0.0;
};

/// The inverted index.
class KeyframeDatabase {
 public:
  /// Add (or replace) a keyframe's BoW vector.
  void add(KeyframeId keyframe, const BowVector& bow);
  /// Remove a keyframe (no-op when absent).
  void erase(KeyframeId keyframe);
  void clear();
  std::size_t size() const { return bows_.size(); }

  /// Relocalisation candidates of `bow` (see the header comment); `covisibles(kf)` gives the
  /// up to 10 best covisible keyframes of a keyframe. The `exclude`d keyframes are not
  /// candidates and do not raise the bar for the others.
  std::vector<PlaceCandidate> relocalisation_candidates(
      const BowVector& bow, const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles,
      const std::set<KeyframeId>& exclude = {}) const;

  /// Loop candidates of keyframe `bow` (ORB-SLAM2's DetectLoopCandidates; our code in
  /// src/place/loop_candidates.cc): as the relocalisation query, but keyframes in `exclude`
  /// (the query keyframe and its covisible ones) are not considered and a keyframe must score
  /// at least `min_score` (the query's lowest score against its covisible keyframes).
  std::vector<PlaceCandidate> loop_candidates(
      const BowVector& bow, const std::set<KeyframeId>& exclude, double min_score,
      const std::function<std::vector<KeyframeId>(KeyframeId)>& covisibles) const;

 private:
  std::map<WordId, std::set<KeyframeId>> inverted_;
  std::map<KeyframeId, BowVector> bows_;
};

}  // namespace rdh::place
