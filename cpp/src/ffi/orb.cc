#include "rdh/ffi/orb.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/orb/extractor.h"
#include "rdh/orb/matcher.h"
#include "rdhslam/src/ffi.rs.h"

#include <limits>
#include <stdexcept>
#include <string>

namespace rdh::ffi {
namespace {

// A cv::Mat header over a row-major 8-bit buffer of exactly width x height bytes.
cv::Mat wrap_gray(rust::Slice<const std::uint8_t> data, std::size_t width, std::size_t height,
                  const char* what) {
  constexpr std::size_t kMaxSide = static_cast<std::size_t>(std::numeric_limits<int>::max());
  if (width == 0 || height == 0 || width > kMaxSide || height > kMaxSide ||
      width > std::numeric_limits<std::size_t>::max() / height) {
    throw std::invalid_argument(std::string(what) + ": bad image size " + std::to_string(width) +
                                "x" + std::to_string(height));
  }
  if (data.size() != width * height) {
    throw std::invalid_argument(std::string(what) + " buffer holds " + std::to_string(data.size()) +
                                " bytes, a " + std::to_string(width) + "x" +
                                std::to_string(height) + " image needs " +
                                std::to_string(width * height));
  }
  // cv::Mat takes a non-const pointer; the extractor never writes through it.
  return cv::Mat(static_cast<int>(height), static_cast<int>(width), CV_8UC1,
                 const_cast<std::uint8_t*>(data.data()));
}

}  // namespace

OrbFeatures extract_orb(rust::Slice<const std::uint8_t> gray, std::size_t width, std::size_t height,
                        rust::Slice<const std::uint8_t> mask, const OrbSettings& settings) {
  return guarded("extract_orb", [&] {
    const cv::Mat image = wrap_gray(gray, width, height, "grey image");
    const cv::Mat mask_mat = mask.empty() ? cv::Mat() : wrap_gray(mask, width, height, "mask");
    const rdh::orb::Features f = rdh::orb::extract_orb(image, mask_mat, to_orb_settings(settings));
    OrbFeatures out;
    out.keypoints.reserve(f.keypoints.size());
    for (const auto& k : f.keypoints) {
      out.keypoints.push_back(OrbKeypoint{k.x, k.y, k.level, k.angle, k.response, k.size});
    }
    out.descriptors.reserve(f.descriptors.size());
    for (std::uint8_t b : f.descriptors) out.descriptors.push_back(b);
    return out;
  });
}

rust::Vec<DescriptorMatch> match_descriptors(rust::Slice<const std::uint8_t> query,
                                             rust::Slice<const std::uint8_t> train,
                                             const MatchOptions& options) {
  return guarded("match_descriptors", [&] {
    for (const auto* buffer : {&query, &train}) {
      if (buffer->size() % rdh::orb::kDescriptorBytes != 0) {
        throw std::invalid_argument(std::string(buffer == &query ? "query" : "train") +
                                    " descriptor buffer length " + std::to_string(buffer->size()) +
                                    " is not a multiple of 32");
      }
    }
    rdh::orb::MatchOptions o;
    o.max_distance = options.max_distance;
    o.ratio = options.ratio;
    o.cross_check = options.cross_check;
    o.min_distance_rejection = options.min_distance_rejection;
    o.min_distance_floor = options.min_distance_floor;
    const auto matches =
        rdh::orb::match_brute_force(query.data(), query.size() / rdh::orb::kDescriptorBytes,
                                    train.data(), train.size() / rdh::orb::kDescriptorBytes, o);
    rust::Vec<DescriptorMatch> out;
    out.reserve(matches.size());
    for (const auto& m : matches) out.push_back(DescriptorMatch{m.query, m.train, m.distance});
    return out;
  });
}

}  // namespace rdh::ffi
