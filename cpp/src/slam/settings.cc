#include "rdh/slam/settings.h"

#include "rdh/orb/extractor.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rdh::slam {

void validate(const SlamSettings& s) {
  const auto bad = [](const std::string& m) { throw std::invalid_argument("SLAM settings: " + m); };
  const auto& c = s.camera;
  if (!(c.fx > 0 && c.fy > 0 && std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) &&
        std::isfinite(c.cy))) {
    bad("Camera.fx, Camera.fy must be finite and > 0, Camera.cx, Camera.cy finite");
  }
  if (c.width <= 0 || c.height <= 0) bad("the image size must be positive");
  if (!(c.bf > 0 && std::isfinite(c.bf))) bad("Camera.bf must be finite and > 0");
  if (!(c.min_depth > 0 && c.max_depth > c.min_depth && std::isfinite(c.max_depth))) {
    bad("the depth range must satisfy 0 < min < max < inf");
  }
  if (!(s.close_depth > 0 && std::isfinite(s.close_depth))) bad("ThDepth must be > 0");
  if (s.min_init_points < 10) bad("the initialisation needs at least 10 points");
  if (s.max_frames_between_keyframes < 1 || s.min_frames_between_keyframes < 0) {
    bad("keyframe spacing must be >= 1 (max) and >= 0 (min)");
  }
  if (s.mapping_delay_frames < 0) bad("the mapping delay must be >= 0 frames");
  if (s.ba_window_keyframes < 0 || s.ba_window_keyframes == 1) {
    bad("the local BA window must be 0 (no bound) or >= 2 keyframes");
  }
  if (s.ba_fixed_keyframes < 0) bad("the local BA fixed keyframes must be >= 0 (0 = no bound)");
  if (s.relocalisation_frames < 0) bad("the relocalisation frames must be >= 0");
  if (!(s.brute_force_ratio > 0 && s.brute_force_ratio <= 1)) {
    bad("the brute-force ratio must be in (0, 1]");
  }
  orb::validate(s.orb);
}

}  // namespace rdh::slam
