// Looking descriptors up in the tree and checking a tree's structure.
#include "rdh/place/vocabulary.h"

#include "rdh/orb/matcher.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace rdh::place {

void Vocabulary::finish_tree(const std::string& name) {
  const auto bad = [&](const std::string& m) {
    throw std::runtime_error("vocabulary " + name + ": " + m);
  };
  if (nodes_.empty()) bad("no root node");
  words_.clear();
  for (auto& n : nodes_) n.children.clear();
  nodes_[0].level = 0;
  nodes_[0].word = -1;
  for (std::size_t id = 1; id < nodes_.size(); ++id) {
    VocabularyNode& n = nodes_[id];
    // Parents come before children (DBoW2 writes the tree breadth first), so one pass works.
    if (n.parent >= id) bad("node " + std::to_string(id) + " names a later parent");
    VocabularyNode& p = nodes_[n.parent];
    if (p.word >= 0) bad("node " + std::to_string(id) + " has a leaf as parent");
    p.children.push_back(static_cast<NodeId>(id));
    n.level = p.level + 1;
    if (n.level > L_) {
      bad("node " + std::to_string(id) + " is at level " + std::to_string(n.level) +
          ", deeper than the declared depth " + std::to_string(L_));
    }
  }
  for (std::size_t id = 0; id < nodes_.size(); ++id) {
    VocabularyNode& n = nodes_[id];
    if (n.word >= 0) {
      n.word = static_cast<std::int64_t>(words_.size());
      words_.push_back(static_cast<NodeId>(id));
    } else if (n.children.empty()) {
      // Typical of a truncated file: the last inner nodes lost their children.
      bad("inner node " + std::to_string(id) + " has no children (truncated file?)");
    }
    if (static_cast<int>(n.children.size()) > k_) {
      bad("node " + std::to_string(id) + " has " + std::to_string(n.children.size()) +
          " children, more than the branching " + std::to_string(k_));
    }
  }
  if (words_.empty()) bad("no words");
}

WordId Vocabulary::word_of(const std::uint8_t* descriptor, int level, NodeId* node_at_level) const {
  NodeId id = 0;
  if (node_at_level != nullptr) *node_at_level = 0;
  while (!nodes_[id].children.empty()) {
    NodeId best = nodes_[id].children.front();
    int best_distance = std::numeric_limits<int>::max();
    for (NodeId c : nodes_[id].children) {
      const int d = orb::hamming256(descriptor, nodes_[c].descriptor.data());
      if (d < best_distance) {
        best_distance = d;
        best = c;
      }
    }
    id = best;
    if (node_at_level != nullptr && nodes_[id].level <= level) *node_at_level = id;
  }
  return static_cast<WordId>(nodes_[id].word);
}

void Vocabulary::transform(const std::uint8_t* descriptors, std::size_t n, int level,
                           BowVector& bow, FeatureVector& features) const {
  bow.clear();
  features.clear();
  if (words_.empty()) throw std::logic_error("vocabulary: transform on an empty vocabulary");
  for (std::size_t i = 0; i < n; ++i) {
    NodeId node = 0;
    const WordId w = word_of(descriptors + orb::kDescriptorBytes * i, level, &node);
    const double weight = nodes_[words_[w]].weight;
    // A word in every training image carries no information (IDF 0); DBoW2 leaves it out.
    if (weight > 0) {
      bow[w] += weight;
      features[node].push_back(static_cast<std::uint32_t>(i));
    }
  }
  double sum = 0.0;
  for (const auto& [w, v] : bow) sum += v;
  if (sum > 0) {
    for (auto& [w, v] : bow) v /= sum;
  }
}

BowVector Vocabulary::transform(const std::uint8_t* descriptors, std::size_t n) const {
  BowVector bow;
  FeatureVector features;
  transform(descriptors, n, 0, bow, features);
  return bow;
}

int direct_index_level(const Vocabulary& vocabulary) { return std::max(1, vocabulary.depth() - 4); }

}  // namespace rdh::place
