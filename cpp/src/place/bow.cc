#include "rdh/place/bow.h"

#include <cmath>

namespace rdh::place {

double l1_score(const BowVector& a, const BowVector& b) {
  // For L1-normalised vectors |a - b|_1 = 2 - sum over common words of (|a_i| + |b_i| -
  // |a_i - b_i|), so only common words need visiting (DBoW2's L1Scoring).
  double common = 0.0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->first < ib->first) {
      ++ia;
    } else if (ib->first < ia->first) {
      ++ib;
    } else {
      common += std::abs(ia->second) + std::abs(ib->second) - std::abs(ia->second - ib->second);
      ++ia;
      ++ib;
    }
  }
  return 0.5 * common;
}

}  // namespace rdh::place
