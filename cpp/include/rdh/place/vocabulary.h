// A visual vocabulary for 256-bit ORB descriptors (DBoW2's design, Galvez-Lopez & Tardos 2012,
// our code): a tree of branching k and depth L built by hierarchical k-majority clustering
// (k-medians under the Hamming distance: a cluster centre is the bitwise majority of its
// descriptors), the leaves are the words. Each word has an IDF weight log(N / n_i) (N training
// images, n_i of them containing the word); an image's BoW vector sums the weights of its
// features' words and is L1-normalised; two vectors are compared with the L1 score.
//
// Files are DBoW2's text format, the format of ORB-SLAM2's ORBvoc.txt, so a user's vocabulary
// loads: a first line `k L scoringType weightingType`, then one line per node after the root,
// parents before children: `parentId isLeaf d0 d1 ... d31 weight` (the descriptor as 32 decimal
// bytes). Node ids are line numbers (root = 0); word ids follow the order of the leaf lines.
// Only L1 scoring with TF-IDF weighting (types 0 0, what ORB-SLAM2 uses) is implemented; other
// types are rejected when loading.
#pragma once

#include "rdh/orb/types.h"
#include "rdh/place/bow.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rdh::place {

/// One 256-bit descriptor.
using Descriptor = std::array<std::uint8_t, orb::kDescriptorBytes>;

/// Training options.
struct TrainOptions {
  /// Branching factor k (>= 2).
  int branching = 10;
  /// Depth L (levels below the root, >= 1).
  int depth = 4;
  /// Seed of the k-means++ initialisation (training is deterministic for a given seed).
  std::uint64_t seed = 1;
  /// Assignment rounds per clustering at most (they usually settle far earlier).
  int max_iterations = 20;
};

/// One tree node.
struct VocabularyNode {
  NodeId parent = 0;
  std::vector<NodeId> children;
  Descriptor descriptor{};
  /// IDF weight (leaves; 0 for inner nodes).
  double weight = 0.0;
  /// Word id of a leaf, -1 for inner nodes.
  std::int64_t word = -1;
  /// Distance from the root (root 0).
  int level = 0;
};

/// The vocabulary tree.
class Vocabulary {
 public:
  /// Train from the descriptors of `images` (one vector per training image; descriptors
  /// concatenated, 32 bytes each). Throws std::invalid_argument for bad options or no data.
  static Vocabulary train(const std::vector<std::vector<std::uint8_t>>& images,
                          const TrainOptions& options);

  /// Load a DBoW2 text file. Throws std::runtime_error naming the file and line on any
  /// problem (missing, truncated, malformed, unsupported scoring/weighting).
  static Vocabulary load_text(const std::string& path);
  /// Parse the text of a DBoW2 text file; `name` names it in errors.
  static Vocabulary parse_text(const std::string& text, const std::string& name);
  /// Write a DBoW2 text file to exactly `path`. Throws std::runtime_error when it cannot.
  void save_text(const std::string& path) const;
  /// The file text save_text writes.
  std::string to_text() const;

  int branching() const { return k_; }
  int depth() const { return L_; }
  /// DBoW2 scoring and weighting type numbers (0 = L1 norm, 0 = TF-IDF).
  int scoring_type() const { return 0; }
  int weighting_type() const { return 0; }
  std::size_t size() const { return words_.size(); }
  const std::vector<VocabularyNode>& nodes() const { return nodes_; }
  /// Node id of each word.
  const std::vector<NodeId>& words() const { return words_; }

  /// The word of one descriptor, and the node it passed at `level` (clamped to [0, leaf]).
  WordId word_of(const std::uint8_t* descriptor, int level, NodeId* node_at_level) const;
  /// BoW vector (L1-normalised; words of weight 0 left out) and direct index at `level` of
  /// `n` concatenated descriptors.
  void transform(const std::uint8_t* descriptors, std::size_t n, int level, BowVector& bow,
                 FeatureVector& features) const;
  /// BoW vector only.
  BowVector transform(const std::uint8_t* descriptors, std::size_t n) const;
  /// L1 score of two vectors of this vocabulary.
  double score(const BowVector& a, const BowVector& b) const { return l1_score(a, b); }

 private:
  /// Fill levels, children and word ids from parents; check the tree. `name` for errors.
  void finish_tree(const std::string& name);

  int k_ = 0;
  int L_ = 0;
  std::vector<VocabularyNode> nodes_;
  std::vector<NodeId> words_;
};

/// The level of the direct index used for BoW-guided matching: 4 levels above the words
/// (ORB-SLAM2's choice, level 2 of its L = 6 vocabulary), at least level 1.
int direct_index_level(const Vocabulary& vocabulary);

}  // namespace rdh::place
