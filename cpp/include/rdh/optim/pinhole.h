// The pinhole camera of the SLAM core. Images reach the core undistorted, so these four numbers
// are the whole projection: u = fx x / z + cx, v = fy y / z + cy.
#pragma once

namespace rdh::optim {

/// Pinhole intrinsics, pixels.
struct Pinhole {
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
};

}  // namespace rdh::optim
