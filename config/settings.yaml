%YAML:1.0
---
# Virtual stereo baseline x fx (pixels x metres) of ORB-SLAM2's RGB-D model; 0 = 0.08 m x fx.
Camera.bf: 0.000000
# Points nearer than ThDepth baselines are close (new keyframe points, keyframe decision).
ThDepth: 40.000000
# A keyframe is made at least every Camera.fps frames while tracking needs one.
Camera.fps: 30
# ORB extractor: features per frame, pyramid scale and levels, FAST thresholds, cell edge (px).
ORBextractor.nFeatures: 1000
ORBextractor.scaleFactor: 1.200000
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
ORBextractor.cellSize: 30
# Depth accepted as a measurement, metres.
Depth.min: 0.100000
Depth.max: 8.000000
# Weight of a depth-backed keypoint's disparity (bf / z) against its pixel in pose and
# bundle adjustment; 0 = ORB-SLAM2's virtual right coordinate, as noisy as a pixel (a
# depth noise of z^2 px / bf: 0.54 m at 4 m for fx 370); w > 0 models z^2 px / (w bf).
Depth.disparityWeight: 0.000000
# Depth-backed keypoints the first keyframe needs.
Tracking.minInitPoints: 500
# A lost tracker tries relocalisation for this many frames, then starts a new map (chained to
# the last pose by the motion model; it joins the old one when a frame relocalises there while it
# is young, else when loop closing finds a place both have seen); 0 = never.
Tracking.relocalisationFrames: 1
# Reference-keyframe matching: ratio test, and the paper's 2x-minimum-distance rejection (0/1).
Tracking.bruteForceRatio: 0.750000
Tracking.minDistanceRejection: 0
# Local mapping stages (0/1).
LocalMapping.bundleAdjustment: 1
LocalMapping.keyframeCulling: 1
# --deterministic: local mapping takes a keyframe this many frames after it was made and
# counts as busy until then (as a mapping thread does while it works); 0 = at once.
LocalMapping.deterministicDelay: 2
# Local bundle adjustment bounds: keyframes that move (the new one and its strongest
# covisible ones) and keyframes held fixed (those outside that see the most of its points);
# 0 = no bound (ORB-SLAM2: every covisible keyframe, every observer held fixed).
LocalMapping.windowKeyframes: 20
LocalMapping.fixedKeyframes: 20
# New points from keypoints without a close depth, matched in neighbouring keyframes (0/1).
LocalMapping.triangulation: 1
# Pixels the thermal camera does not see: static (use them), exclude (no features) or
# geometric_check (use their features; points made from them steer the pose only
# after several frames found them where a static point would be).
Mask.unknown: "geometric_check"
# Depth holes at most this many pixels wide (beside depth edges) take the colour and
# thermal value seen at the background depth that bounds them; 0 leaves them blank.
# (Filling made more keyframes on synthetic edge-shadow holes: off by default.)
Registration.depthHoleFill: 0
# Place-recognition vocabulary for relocalisation (DBoW2 text format, e.g. ORB-SLAM2's ORBvoc.txt);
# a relative path is relative to this file's folder.
Vocabulary.file: "../third_party/rdhvoc_k10_l4.txt"
# Loop closing (0/1), and the global bundle adjustment after each loop (0/1).
LoopClosing.enabled: 1
LoopClosing.globalBundleAdjustment: 1
