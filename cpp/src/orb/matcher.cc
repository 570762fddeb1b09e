#include "rdh/orb/matcher.h"

#include "rdh/orb/types.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace rdh::orb {
namespace {

struct Nearest {
  int best = std::numeric_limits<int>::max();
  int second = std::numeric_limits<int>::max();
  std::size_t index = 0;
};

Nearest nearest(const std::uint8_t* d, const std::uint8_t* set, std::size_t n) {
  Nearest r;
  for (std::size_t j = 0; j < n; ++j) {
    const int dist = hamming256(d, set + kDescriptorBytes * j);
    if (dist < r.best) {
      r.second = r.best;
      r.best = dist;
      r.index = j;
    } else if (dist < r.second) {
      r.second = dist;
    }
  }
  return r;
}

std::size_t count_of(const std::vector<std::uint8_t>& buffer, const char* what) {
  if (buffer.size() % kDescriptorBytes != 0) {
    throw std::invalid_argument(std::string(what) + " descriptor buffer length " +
                                std::to_string(buffer.size()) + " is not a multiple of 32");
  }
  return buffer.size() / kDescriptorBytes;
}

}  // namespace

int hamming256(const std::uint8_t* a, const std::uint8_t* b) {
  int d = 0;
  for (std::size_t k = 0; k < kDescriptorBytes; k += 8) {
    std::uint64_t x = 0;
    std::uint64_t y = 0;
    std::memcpy(&x, a + k, 8);
    std::memcpy(&y, b + k, 8);
    d += __builtin_popcountll(x ^ y);
  }
  return d;
}

std::vector<Match> match_brute_force(const std::vector<std::uint8_t>& query,
                                     const std::vector<std::uint8_t>& train,
                                     const MatchOptions& options) {
  const std::size_t nq = count_of(query, "query");
  const std::size_t nt = count_of(train, "train");
  return match_brute_force(query.data(), nq, train.data(), nt, options);
}

std::vector<Match> match_brute_force(const std::uint8_t* query, std::size_t n_query,
                                     const std::uint8_t* train, std::size_t n_train,
                                     const MatchOptions& options) {
  if (options.max_distance < 0 || options.max_distance > 256) {
    throw std::invalid_argument("match max_distance must be in 0..=256 (got " +
                                std::to_string(options.max_distance) + ")");
  }
  if (!(options.ratio <= 1.0F)) {
    throw std::invalid_argument("match ratio must be <= 1 (0 disables the test), got " +
                                std::to_string(options.ratio));
  }
  if (options.min_distance_floor < 0) {
    throw std::invalid_argument("match min_distance_floor must be >= 0");
  }
  std::vector<Match> out;
  if (n_query == 0 || n_train == 0) return out;
  std::vector<std::size_t> reverse;
  if (options.cross_check) {
    reverse.resize(n_train);
    for (std::size_t j = 0; j < n_train; ++j) {
      reverse[j] = nearest(train + kDescriptorBytes * j, query, n_query).index;
    }
  }
  for (std::size_t i = 0; i < n_query; ++i) {
    const Nearest r = nearest(query + kDescriptorBytes * i, train, n_train);
    if (r.best > options.max_distance) continue;
    if (options.ratio > 0.0F && n_train > 1 &&
        !(static_cast<float>(r.best) < options.ratio * static_cast<float>(r.second))) {
      continue;
    }
    if (options.cross_check && reverse[r.index] != i) continue;
    out.push_back({i, r.index, r.best});
  }
  if (options.min_distance_rejection && !out.empty()) {
    int d_min = out.front().distance;
    for (const auto& m : out) d_min = std::min(d_min, m.distance);
    const int limit = std::max(2 * d_min, options.min_distance_floor);
    out.erase(
        std::remove_if(out.begin(), out.end(), [&](const Match& m) { return m.distance > limit; }),
        out.end());
  }
  return out;
}

}  // namespace rdh::orb
