%YAML:1.0
# TUM RGB-D "freiburg1" (fr1_*) sequences.
# Published TUM RGB-D benchmark Kinect calibration, in the ORB-SLAM2 / VOOM camera-file keys
# (the values ORB-SLAM2 ships in its TUM1.yaml).

#--------------------------------------------------------------------------------------------
# Camera (required: fx, fy, cx, cy, k1, k2, p1, p2, width, height; k3 is optional, default 0)
#--------------------------------------------------------------------------------------------
# Calibration and distortion, OpenCV radial-tangential model (k1, k2, p1, p2, k3).
# fr1 images are distorted: note the non-zero coefficients.
Camera.fx: 517.306408
Camera.fy: 516.469215
Camera.cx: 318.643040
Camera.cy: 255.313989

Camera.k1: 0.262383
Camera.k2: -0.953104
Camera.p1: -0.005358
Camera.p2: 0.002628
Camera.k3: 1.163314

Camera.width: 640
Camera.height: 480

# Optional keys (defaults: fps 30, RGB 1, bf 40, ThDepth 40, DepthMapFactor 5000).
# Frames per second (also the maximum number of frames between keyframes).
Camera.fps: 30.0
# Colour order of the images (0: BGR, 1: RGB).
Camera.RGB: 1
# IR projector baseline times fx (approximately), m px; gives u_right = u - bf / z.
Camera.bf: 40.0
# Close/far threshold: close points have z < ThDepth * bf / fx.
ThDepth: 40.0
# Depth image value per metre.
DepthMapFactor: 5000.0

#--------------------------------------------------------------------------------------------
# ORB extractor (ORB-SLAM2 keys; optional, the values below are the defaults)
#--------------------------------------------------------------------------------------------
ORBextractor.nFeatures: 1000
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7

#--------------------------------------------------------------------------------------------
# voom keys: all optional with defaults (see the Visit lists in include/voom/core/config.h);
# set them here or override one with `voom run --set Key=Value`.
#--------------------------------------------------------------------------------------------
# Tracking.* (optional, defaults): matchThHigh 100, matchThLow 50, ratioFrame 0.9,
#   ratioLocalMap 0.8, chi2Mono 5.991, chi2Stereo 7.815, minTracked 30, maxFrames 0 (= Camera.fps)
#   disparitySigma 1, depthEdgeRadius 2, depthEdgeTolerance 0.05 (0 = off), farDepth 1,
#   confirmSnapByMap 0 (0|1), mapDriftByMajority 0 (0|1)
# Mapping.* (optional, defaults): baIterationsFirst 5, baIterationsSecond 10,
#   covisibleKeyframes 10, keyframeRedundancy 0.9, bundleAdjustmentLag 2, fuseCorrectedWindow 1 (0|1),
#   confirmCorrectionByOldMap 1 (0|1)
# Objects.* (optional, defaults): mode full (off|odometry|mapping|full), association da4
#   (da1|da2|da3|da4), observation m2 (m1|m2), minScore 0.2, minBoxArea 300,
#   maxBoxAreaFraction 0.5, duplicateIouSame 0.3, duplicateIouOther 0.6, iouThreshold 0.3,
#   nwdConstant 10, nwdThreshold 0.005, minPointsNew 5, cullMinKeyframes 2, cullAfterKeyframes 5
