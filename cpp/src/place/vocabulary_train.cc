// Training: hierarchical k-majority clustering, breadth first, then IDF weights.
//
// Each node's descriptors are split into at most k clusters: k-means++ seeding (D^2-weighted,
// from a seeded Mersenne Twister so training is repeatable), then rounds of nearest-centre
// assignment (Hamming; ties to the lower centre) and bitwise-majority centres until no
// assignment changes. Members are finally assigned to the nearest final centre with the same
// tie rule the lookup uses, so a training descriptor always descends to the leaf it built.
// A child becomes a leaf at depth L or when it holds a single distinct descriptor.
#include "rdh/place/vocabulary.h"

#include "rdh/orb/matcher.h"

#include <array>
#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <utility>

namespace rdh::place {
namespace {

using Members = std::vector<std::uint32_t>;

double uniform01(std::mt19937_64& rng) {
  // 53 random bits: the same number on every platform (std::uniform_real_distribution is not
  // specified bit for bit).
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

Descriptor majority(const std::vector<Descriptor>& all, const Members& members) {
  std::array<std::uint32_t, 256> ones{};
  for (std::uint32_t m : members) {
    const Descriptor& d = all[m];
    for (std::size_t b = 0; b < d.size(); ++b) {
      const unsigned byte = d[b];
      for (unsigned bit = 0; bit < 8; ++bit) ones[b * 8 + bit] += (byte >> bit) & 1U;
    }
  }
  Descriptor out{};
  for (std::size_t i = 0; i < ones.size(); ++i) {
    if (2 * static_cast<std::size_t>(ones[i]) > members.size()) {
      out[i / 8] = static_cast<std::uint8_t>(out[i / 8] | (1U << (i % 8)));
    }
  }
  return out;
}

std::size_t nearest(const Descriptor& d, const std::vector<Descriptor>& centres) {
  std::size_t best = 0;
  int best_distance = std::numeric_limits<int>::max();
  for (std::size_t c = 0; c < centres.size(); ++c) {
    const int dist = orb::hamming256(d.data(), centres[c].data());
    if (dist < best_distance) {
      best_distance = dist;
      best = c;
    }
  }
  return best;
}

// Up to k centres by k-means++; fewer when there are fewer distinct descriptors.
std::vector<Descriptor> seed_centres(const std::vector<Descriptor>& all, const Members& members,
                                     int k, std::mt19937_64& rng) {
  std::vector<Descriptor> centres;
  centres.push_back(all[members[rng() % members.size()]]);
  std::vector<double> d2(members.size());
  for (std::size_t i = 0; i < members.size(); ++i) {
    const double d = orb::hamming256(all[members[i]].data(), centres[0].data());
    d2[i] = d * d;
  }
  while (static_cast<int>(centres.size()) < k) {
    double total = 0.0;
    for (double v : d2) total += v;
    if (total <= 0) break;  // every member equals a centre already
    const double r = uniform01(rng) * total;
    double acc = 0.0;
    std::size_t pick = members.size() - 1;
    for (std::size_t i = 0; i < members.size(); ++i) {
      acc += d2[i];
      if (acc > r && d2[i] > 0) {
        pick = i;
        break;
      }
    }
    if (d2[pick] <= 0) break;
    centres.push_back(all[members[pick]]);
    for (std::size_t i = 0; i < members.size(); ++i) {
      const double d = orb::hamming256(all[members[i]].data(), centres.back().data());
      d2[i] = std::min(d2[i], d * d);
    }
  }
  return centres;
}

// Split `members` into clusters: (centre, members) pairs, none empty.
std::vector<std::pair<Descriptor, Members>> cluster(const std::vector<Descriptor>& all,
                                                    const Members& members, const TrainOptions& o,
                                                    std::mt19937_64& rng) {
  std::vector<Descriptor> centres = seed_centres(all, members, o.branching, rng);
  std::vector<std::size_t> assignment(members.size(), centres.size());
  for (int it = 0; it < o.max_iterations; ++it) {
    bool changed = false;
    for (std::size_t i = 0; i < members.size(); ++i) {
      const std::size_t c = nearest(all[members[i]], centres);
      changed = changed || c != assignment[i];
      assignment[i] = c;
    }
    if (!changed) break;
    std::vector<Members> groups(centres.size());
    for (std::size_t i = 0; i < members.size(); ++i) groups[assignment[i]].push_back(members[i]);
    for (std::size_t c = 0; c < centres.size(); ++c) {
      if (!groups[c].empty()) centres[c] = majority(all, groups[c]);
    }
  }
  std::vector<Members> groups(centres.size());
  for (std::size_t i = 0; i < members.size(); ++i) {
    groups[nearest(all[members[i]], centres)].push_back(members[i]);
  }
  std::vector<std::pair<Descriptor, Members>> out;
  for (std::size_t c = 0; c < centres.size(); ++c) {
    if (!groups[c].empty()) out.emplace_back(centres[c], std::move(groups[c]));
  }
  return out;
}

bool single_distinct(const std::vector<Descriptor>& all, const Members& members) {
  for (std::uint32_t m : members) {
    if (all[m] != all[members.front()]) return false;
  }
  return true;
}

}  // namespace

Vocabulary Vocabulary::train(const std::vector<std::vector<std::uint8_t>>& images,
                             const TrainOptions& o) {
  if (o.branching < 2 || o.branching > 20) {
    throw std::invalid_argument("vocabulary training: branching must be in [2, 20] (DBoW2)");
  }
  if (o.depth < 1 || o.depth > 10) {
    throw std::invalid_argument("vocabulary training: depth must be in [1, 10] (DBoW2)");
  }
  if (o.max_iterations < 1) {
    throw std::invalid_argument("vocabulary training: max_iterations must be >= 1");
  }
  std::vector<Descriptor> all;
  std::vector<std::uint32_t> image_of;
  for (std::size_t im = 0; im < images.size(); ++im) {
    if (images[im].size() % orb::kDescriptorBytes != 0) {
      throw std::invalid_argument("vocabulary training: image " + std::to_string(im) +
                                  " has a descriptor buffer not a multiple of 32 bytes");
    }
    for (std::size_t off = 0; off < images[im].size(); off += orb::kDescriptorBytes) {
      Descriptor d;
      std::memcpy(d.data(), images[im].data() + off, orb::kDescriptorBytes);
      all.push_back(d);
      image_of.push_back(static_cast<std::uint32_t>(im));
    }
  }
  if (all.size() < 2) throw std::invalid_argument("vocabulary training: fewer than 2 descriptors");
  if (all.size() > std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument("vocabulary training: too many descriptors");
  }

  Vocabulary v;
  v.k_ = o.branching;
  v.L_ = o.depth;
  v.nodes_.emplace_back();
  std::mt19937_64 rng(o.seed);
  // Breadth first: nodes are numbered in the order DBoW2's text files list them.
  std::deque<std::pair<NodeId, Members>> queue;
  Members root(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) root[i] = static_cast<std::uint32_t>(i);
  queue.emplace_back(0, std::move(root));
  while (!queue.empty()) {
    auto [id, members] = std::move(queue.front());
    queue.pop_front();
    for (auto& [centre, group] : cluster(all, members, o, rng)) {
      VocabularyNode child;
      child.parent = id;
      child.descriptor = centre;
      child.level = v.nodes_[id].level + 1;
      const bool leaf = child.level >= o.depth || single_distinct(all, group);
      child.word = leaf ? 0 : -1;
      const NodeId cid = static_cast<NodeId>(v.nodes_.size());
      v.nodes_.push_back(child);
      if (!leaf) queue.emplace_back(cid, std::move(group));
    }
  }
  v.finish_tree("(training)");

  // IDF: log(N / n_i), n_i the images with at least one descriptor in word i.
  std::vector<std::uint32_t> images_with(v.words_.size(), 0);
  std::vector<std::int64_t> last_image(v.words_.size(), -1);
  for (std::size_t i = 0; i < all.size(); ++i) {
    const WordId w = v.word_of(all[i].data(), 0, nullptr);
    if (last_image[w] != image_of[i]) {
      last_image[w] = image_of[i];
      ++images_with[w];
    }
  }
  const double n_images = static_cast<double>(images.size());
  for (std::size_t w = 0; w < v.words_.size(); ++w) {
    const double n = std::max<double>(images_with[w], 1.0);
    v.nodes_[v.words_[w]].weight = std::log(n_images / n);
  }
  return v;
}

}  // namespace rdh::place
