// Bridge adapter of the ORB module: wraps the grey image and mask slices the Rust side passes
// (row-major, no padding) in cv::Mat headers without copying, calls rdh::orb, and fills the
// shared structs declared in src/ffi.rs (only declared here; the cxx-generated code defines them).
#pragma once

#include "rust/cxx.h"

#include <cstddef>
#include <cstdint>

namespace rdh::ffi {

struct OrbSettings;
struct OrbFeatures;
struct MatchOptions;
struct DescriptorMatch;

/// ORB features of a `width` x `height` grey image; `mask` is empty or of the same size
/// (non-zero = masked). Throws std::invalid_argument for wrong buffer sizes or settings.
OrbFeatures extract_orb(rust::Slice<const std::uint8_t> gray, std::size_t width, std::size_t height,
                        rust::Slice<const std::uint8_t> mask, const OrbSettings& settings);

/// Brute-force Hamming matching of two concatenated 32-byte descriptor buffers.
rust::Vec<DescriptorMatch> match_descriptors(rust::Slice<const std::uint8_t> query,
                                             rust::Slice<const std::uint8_t> train,
                                             const MatchOptions& options);

}  // namespace rdh::ffi
