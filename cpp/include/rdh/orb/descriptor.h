// Orientation and steered BRIEF (Rublee et al. 2011).
//
// Orientation: the angle of the vector from the keypoint to the intensity centroid of the disc
// of radius kPatchRadius around it (moments m10, m01 of the raw level image).
// Descriptor: 256 binary tests I(p) < I(q) on the Gaussian-smoothed level image (7x7, sigma 2),
// with each test pair (p, q) rotated by the keypoint's angle and rounded to the nearest pixel.
// The pairs are our own fixed-seed Gaussian draw (BRIEF's G II, sigma = 31 / 5, inside the disc
// of radius 15; scripts/gen_brief_pattern.py), so a rotated pair stays within 16 pixels of the
// centre. The caller guarantees that the keypoint is at least kPatchBorder pixels from the edge.
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>

namespace rdh::orb {

/// Radius of the orientation disc and of the test-pair disc, level pixels.
constexpr int kPatchRadius = 15;
/// Half-size of the smoothing kernel applied before the binary tests.
constexpr int kBlurRadius = 3;
/// Every level pixel read for a keypoint (raw or through the blur) lies within this distance:
/// pattern radius 15, +1 for rounding a rotated point, +3 for the blur kernel.
constexpr int kPatchBorder = kPatchRadius + 1 + kBlurRadius;

/// The 256 test pairs {px, py, qx, qy} relative to the keypoint (level pixels).
const std::array<std::array<std::int8_t, 4>, 256>& brief_pattern();

/// Intensity-centroid orientation at (x, y) of a CV_8UC1 image, radians in [0, 2*pi).
float intensity_centroid_angle(const cv::Mat& image, int x, int y);

/// Smooth a level image the way the descriptor expects (7x7 Gaussian, sigma 2, reflect-101).
cv::Mat smooth_for_descriptor(const cv::Mat& image);

/// Steered BRIEF of the keypoint at (x, y) with `angle` on a smoothed CV_8UC1 image; writes 32
/// bytes to `out`.
void steered_brief(const cv::Mat& smoothed, int x, int y, float angle, std::uint8_t* out);

}  // namespace rdh::orb
