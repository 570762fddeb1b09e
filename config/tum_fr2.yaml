%YAML:1.0
---
# rdhslam rig calibration for TUM RGB-D benchmark sequences of the Freiburg 2 (fr2) Kinect
# (rgbd_dataset_freiburg2_*). The benchmark's depth images are registered to the colour
# images, so the rig is one pinhole camera with the colour intrinsics; no thermal camera (run with
# --no-thermal-mask). Intrinsics as published on the benchmark's "File Formats" / camera
# calibration page (cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats), the values of
# ORB-SLAM2's Examples/RGB-D/TUM2.yaml. Depth PNGs store 5000 units per metre.
# Distortion k1 k2 p1 p2 k3 (OpenCV order) of the colour camera, which the depth shares.
depth_width: 640
depth_height: 480
depth_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 520.90862, 0., 325.141442, 0., 521.007327, 249.701764, 0., 0., 1. ]
depth_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.231222, -0.784899, -0.003257, -0.000105, 0.917205 ]
depth_factor: 5000.
rgb_width: 640
rgb_height: 480
rgb_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 520.90862, 0., 325.141442, 0., 521.007327, 249.701764, 0., 0., 1. ]
rgb_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.231222, -0.784899, -0.003257, -0.000105, 0.917205 ]
# depth->rgb: p_in_rgb = R_d_rgb * p_in_depth + t_d_rgb (metres); registered depth: identity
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
