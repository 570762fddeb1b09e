// Bag-of-words vectors of one image (DBoW2's model, our code): a sparse word -> weight vector,
// L1-normalised, and the "direct index" that groups an image's features by the vocabulary node
// they pass at a chosen level, so matching between two images compares only features that fell
// into the same node (ORB-SLAM2's SearchByBoW).
#pragma once

#include <cstdint>
#include <map>
#include <vector>

namespace rdh::place {

using WordId = std::uint32_t;
using NodeId = std::uint32_t;

/// Word -> weight; ordered by word so scoring is a merge and iteration is repeatable.
using BowVector = std::map<WordId, double>;

/// Node (at the direct-index level) -> indices of the features that passed it, ascending.
using FeatureVector = std::map<NodeId, std::vector<std::uint32_t>>;

/// DBoW2's L1 score of two L1-normalised vectors: 1 - 0.5 * |a - b|_1, in [0, 1]
/// (1 for equal vectors, 0 for vectors without a common word).
double l1_score(const BowVector& a, const BowVector& b);

}  // namespace rdh::place
