%YAML:1.0
# Synthetic sequences written by `voom synth` (640x480, the default). Each generated
# sequence also carries its own camera.yaml (the same values, scaled when --width/--height
# change the image size).
# Intrinsics: the TUM fr1 values rounded (fx 517.3, fy 516.5, cx 318.6, cy 255.3) and
# no distortion: the ray caster renders an ideal pinhole image.
Camera.fx: 517.3
Camera.fy: 516.5
Camera.cx: 318.6
Camera.cy: 255.3
Camera.k1: 0.0
Camera.k2: 0.0
Camera.p1: 0.0
Camera.p2: 0.0
Camera.k3: 0.0
Camera.width: 640
Camera.height: 480
# 30 Hz; colour PNGs are written in RGB order on disk (cv::imwrite of BGR data).
Camera.fps: 30.0
Camera.RGB: 1
# Virtual stereo baseline times fx (m px) and the close-point threshold (in baselines),
# as for the Kinect files.
Camera.bf: 40.0
ThDepth: 40.0
# 16-bit depth PNG value per metre; 0 = no reading.
DepthMapFactor: 5000.0
# The ray caster exposes every row at once: no rolling shutter.
Tracking.rollingShutterReadout: 0.0
