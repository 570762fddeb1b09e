#include "rdh/ffi/place.h"

#include "rdh/ffi/guard.h"
#include "rdh/orb/types.h"
#include "rdh/place/vocabulary.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <string>

namespace rdh::ffi {
namespace {

rdh::place::BowVector to_bow(rust::Slice<const BowEntry> entries) {
  rdh::place::BowVector out;
  for (const auto& e : entries) out[e.word] += e.value;
  return out;
}

}  // namespace

Vocabulary::Vocabulary(std::shared_ptr<const rdh::place::Vocabulary> impl)
    : impl_(std::move(impl)) {}

void Vocabulary::save_text(rust::Str path) const {
  guarded("Vocabulary::save_text", [&] { impl_->save_text(std::string(path)); });
}

VocabularyInfo Vocabulary::info() const {
  VocabularyInfo out;
  out.branching = impl_->branching();
  out.depth = impl_->depth();
  out.words = impl_->size();
  out.nodes = impl_->nodes().size();
  out.scoring_type = impl_->scoring_type();
  out.weighting_type = impl_->weighting_type();
  return out;
}

rust::Vec<BowEntry> Vocabulary::bow_vector(rust::Slice<const std::uint8_t> descriptors) const {
  return guarded("Vocabulary::bow_vector", [&] {
    if (descriptors.size() % rdh::orb::kDescriptorBytes != 0) {
      throw std::invalid_argument("bow_vector: " + std::to_string(descriptors.size()) +
                                  " bytes is not a whole number of 32-byte descriptors");
    }
    const auto bow =
        impl_->transform(descriptors.data(), descriptors.size() / rdh::orb::kDescriptorBytes);
    rust::Vec<BowEntry> out;
    for (const auto& [w, v] : bow) out.push_back(BowEntry{w, v});
    return out;
  });
}

double Vocabulary::bow_score(rust::Slice<const BowEntry> a, rust::Slice<const BowEntry> b) const {
  return impl_->score(to_bow(a), to_bow(b));
}

void PlaceDatabase::add(std::int64_t keyframe, rust::Slice<const BowEntry> bow) {
  db_.add(keyframe, to_bow(bow));
}

void PlaceDatabase::erase(std::int64_t keyframe) { db_.erase(keyframe); }

void PlaceDatabase::set_covisibles(std::int64_t keyframe,
                                   rust::Slice<const std::int64_t> covisibles) {
  covisibles_[keyframe] = std::vector<long>(covisibles.begin(), covisibles.end());
}

std::size_t PlaceDatabase::size() const { return db_.size(); }

rust::Vec<PlaceMatch> PlaceDatabase::query(rust::Slice<const BowEntry> bow) const {
  const auto found = db_.relocalisation_candidates(to_bow(bow), [this](long kf) {
    const auto it = covisibles_.find(kf);
    return it == covisibles_.end() ? std::vector<long>{} : it->second;
  });
  rust::Vec<PlaceMatch> out;
  for (const auto& c : found) out.push_back(PlaceMatch{c.keyframe, c.score, c.group_score});
  return out;
}

std::unique_ptr<PlaceDatabase> new_place_database() { return std::make_unique<PlaceDatabase>(); }

std::unique_ptr<Vocabulary> load_vocabulary(rust::Str path) {
  return guarded("load_vocabulary", [&] {
    return std::make_unique<Vocabulary>(std::make_shared<const rdh::place::Vocabulary>(
        rdh::place::Vocabulary::load_text(std::string(path))));
  });
}

std::unique_ptr<Vocabulary> train_vocabulary(rust::Slice<const std::uint8_t> descriptors,
                                             rust::Slice<const std::size_t> counts,
                                             const VocabularyTrainOptions& options) {
  return guarded("train_vocabulary", [&] {
    std::vector<std::vector<std::uint8_t>> images;
    std::size_t offset = 0;
    for (std::size_t c : counts) {
      const std::size_t bytes = c * rdh::orb::kDescriptorBytes;
      if (bytes / rdh::orb::kDescriptorBytes != c || offset + bytes > descriptors.size()) {
        throw std::invalid_argument(
            "train_vocabulary: the counts need more descriptors than given");
      }
      images.emplace_back(descriptors.data() + offset, descriptors.data() + offset + bytes);
      offset += bytes;
    }
    if (offset != descriptors.size()) {
      throw std::invalid_argument("train_vocabulary: descriptors left over after the counts");
    }
    rdh::place::TrainOptions o;
    o.branching = options.branching;
    o.depth = options.depth;
    o.seed = options.seed;
    o.max_iterations = options.max_iterations;
    return std::make_unique<Vocabulary>(
        std::make_shared<const rdh::place::Vocabulary>(rdh::place::Vocabulary::train(images, o)));
  });
}

}  // namespace rdh::ffi
