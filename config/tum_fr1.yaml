%YAML:1.0
---
# rdhslam rig calibration for TUM RGB-D benchmark sequences of the Freiburg 1 (fr1) Kinect
# (rgbd_dataset_freiburg1_*). The benchmark's depth images are registered to the colour
# images, so the rig is one pinhole camera with the colour intrinsics; no thermal camera (run with
# --no-thermal-mask). Intrinsics as published on the benchmark's "File Formats" / camera
# calibration page (cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats), the values of
# ORB-SLAM2's Examples/RGB-D/TUM1.yaml. Depth PNGs store 5000 units per metre.
# Distortion k1 k2 p1 p2 k3 (OpenCV order) of the colour camera, which the depth shares.
depth_width: 640
depth_height: 480
depth_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 517.306408, 0., 318.64304, 0., 516.469215, 255.313989, 0., 0., 1. ]
depth_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.262383, -0.953104, -0.005358, 0.002628, 1.163314 ]
depth_factor: 5000.
rgb_width: 640
rgb_height: 480
rgb_K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 517.306408, 0., 318.64304, 0., 516.469215, 255.313989, 0., 0., 1. ]
rgb_distortion: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.262383, -0.953104, -0.005358, 0.002628, 1.163314 ]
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
