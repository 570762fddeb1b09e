%YAML:1.0
---
# rdhslam rig calibration for Microsoft 7-Scenes sequences (the layout of ../shared/data/7scenes-50):
# depth registered to colour, so one pinhole camera (fx = fy = 585, principal point at the centre,
# the dataset's published intrinsics), no distortion, no thermal camera (run with --no-thermal-mask).
depth_width: 640
depth_height: 480
depth_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 585., 0., 320., 0., 585., 240., 0., 0., 1. ]
depth_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
depth_factor: 1000.
rgb_width: 640
rgb_height: 480
rgb_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 585., 0., 320., 0., 585., 240., 0., 0., 1. ]
rgb_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
# depth->rgb: p_in_rgb = R_d_rgb * p_in_depth + t_d_rgb (metres)
R_d_rgb: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
t_d_rgb: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
