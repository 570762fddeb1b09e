// Brute-force Hamming matching of ORB descriptors.
//
// For each query descriptor the nearest and second-nearest train descriptors are found
// (ties broken by the lower index). A match is kept when its distance is <= max_distance, when
// the ratio test passes (best < ratio * second; ratio <= 0 disables it), optionally when it is
// mutual (the query is also the train descriptor's nearest), and optionally when it passes the
// 2x-minimum-distance rejection of the paper (distance <= max(2 * d_min, min_distance_floor),
// d_min the smallest distance over all matches).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rdh::orb {

/// Matching options.
struct MatchOptions {
  int max_distance = 100;
  float ratio = 0.8F;
  bool cross_check = false;
  bool min_distance_rejection = false;
  int min_distance_floor = 30;
};

/// One match: query index, train index, Hamming distance.
struct Match {
  std::size_t query = 0;
  std::size_t train = 0;
  int distance = 0;
};

/// Hamming distance of two 32-byte descriptors.
int hamming256(const std::uint8_t* a, const std::uint8_t* b);

/// Match `query` against `train` (both 32 bytes per descriptor, concatenated). Sorted by query
/// index. Throws std::invalid_argument for buffer lengths that are not multiples of 32.
std::vector<Match> match_brute_force(const std::vector<std::uint8_t>& query,
                                     const std::vector<std::uint8_t>& train,
                                     const MatchOptions& options);

/// The same on raw buffers of `n_query` and `n_train` descriptors.
std::vector<Match> match_brute_force(const std::uint8_t* query, std::size_t n_query,
                                     const std::uint8_t* train, std::size_t n_train,
                                     const MatchOptions& options);

}  // namespace rdh::orb
