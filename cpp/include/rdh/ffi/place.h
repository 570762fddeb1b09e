// Bridge adapter of the place-recognition vocabulary (rdh::place::Vocabulary) as an opaque type
// behind a UniquePtr on the Rust side. It holds the vocabulary through a shared_ptr, so a SLAM
// system given it keeps it alive on its own.
#pragma once

#include "rdh/place/keyframe_database.h"
#include "rust/cxx.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

namespace rdh::place {
class Vocabulary;
}

namespace rdh::ffi {

struct VocabularyInfo;
struct VocabularyTrainOptions;
struct BowEntry;
struct PlaceMatch;

/// The opaque vocabulary.
class Vocabulary {
 public:
  explicit Vocabulary(std::shared_ptr<const rdh::place::Vocabulary> impl);

  void save_text(rust::Str path) const;
  VocabularyInfo info() const;
  rust::Vec<BowEntry> bow_vector(rust::Slice<const std::uint8_t> descriptors) const;
  double bow_score(rust::Slice<const BowEntry> a, rust::Slice<const BowEntry> b) const;
  const std::shared_ptr<const rdh::place::Vocabulary>& shared() const { return impl_; }

 private:
  std::shared_ptr<const rdh::place::Vocabulary> impl_;
};

/// The keyframe database on its own (for tests of the query): BoW vectors by keyframe id and a
/// covisibility list per keyframe standing in for the map's graph.
class PlaceDatabase {
 public:
  void add(std::int64_t keyframe, rust::Slice<const BowEntry> bow);
  void erase(std::int64_t keyframe);
  void set_covisibles(std::int64_t keyframe, rust::Slice<const std::int64_t> covisibles);
  std::size_t size() const;
  rust::Vec<PlaceMatch> query(rust::Slice<const BowEntry> bow) const;

 private:
  rdh::place::KeyframeDatabase db_;
  std::map<long, std::vector<long>> covisibles_;
};

/// An empty database.
std::unique_ptr<PlaceDatabase> new_place_database();

/// Load a DBoW2 text vocabulary; throws std::runtime_error naming the file and line.
std::unique_ptr<Vocabulary> load_vocabulary(rust::Str path);

/// Train from concatenated descriptors, `counts[i]` descriptors belonging to image i.
std::unique_ptr<Vocabulary> train_vocabulary(rust::Slice<const std::uint8_t> descriptors,
                                             rust::Slice<const std::size_t> counts,
                                             const VocabularyTrainOptions& options);

}  // namespace rdh::ffi
