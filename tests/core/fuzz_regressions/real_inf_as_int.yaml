%YAML:1.0
# TUM RGB-D "freiburg1" Kinect calibration (published by the TUM RGB-D benchmark).
# Keys follow the ORB-S³¾M1 / VOOM camera-file convention.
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
Camera.fps: 30.0
Camera.RGB: 11e308
Camera.bÿÿÿÿÿÿÿÿThDepth: 94.0
DepthMapFactor: 5000.0
ORBextractor.nFeatures: ¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹¹1000
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: !!opencv-matrix.minThFAST: 7
