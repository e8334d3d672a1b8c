#pragma once
// System configuration: the ORB-SLAM2 / VOOM camera-file keys plus voom's own keys.
// Each option struct lists its keys once in Visit(); loading, overriding from the
// command line (`--set Key=Value`), writing and checking all go through that list.
#include <string>
#include <vector>

#include "voom/core/camera.h"

namespace voom {

// ORB extractor (ORB-SLAM2 keys).
struct OrbOptions {
  int num_features = 1000;    // ORBextractor.nFeatures: features per image over all levels
  double scale_factor = 1.2;  // ORBextractor.scaleFactor: pyramid scale between levels
  int num_levels = 8;         // ORBextractor.nLevels
  int initial_fast_threshold = 20;  // ORBextractor.iniThFAST
  int min_fast_threshold = 7;       // ORBextractor.minThFAST: used in cells where the first finds none

  template <class V> void Visit(V&& v) {
    v("ORBextractor.nFeatures", num_features, false);
    v("ORBextractor.scaleFactor", scale_factor, false);
    v("ORBextractor.nLevels", num_levels, false);
    v("ORBextractor.iniThFAST", initial_fast_threshold, false);
    v("ORBextractor.minThFAST", min_fast_threshold, false);
  }
};

// Tracking (voom keys; values from ORB-SLAM2).
struct TrackingOptions {
  int match_threshold_high = 100;  // Tracking.matchThHigh: Hamming distance, strict searches
  int match_threshold_low = 50;    // Tracking.matchThLow: Hamming distance, projection searches
  double ratio_frame = 0.9;        // Tracking.ratioFrame: best/second ratio, frame-to-frame
  double ratio_local_map = 0.8;    // Tracking.ratioLocalMap: best/second ratio, local map search
  double chi2_mono = 5.991;        // Tracking.chi2Mono: 2-DoF outlier threshold (95%)
  double chi2_stereo = 7.815;      // Tracking.chi2Stereo: 3-DoF outlier threshold (95%)
  int min_tracked_points = 30;     // Tracking.minTracked: fewer inliers after the local map = lost
  int max_frames_between_keyframes = 0;  // Tracking.maxFrames: 0 = Camera.fps
  // Tracking.disparitySigma: sigma (px, pyramid level 0) of the virtual right coordinate
  // u - bf / z in the pose and BA residuals; 1 is ORB-SLAM2's stereo value.
  double disparity_sigma = 1.0;
  // Depth at a keypoint is kept only when the depth image agrees with it within
  // Tracking.depthEdgeTolerance (fraction of the depth) over the (2r+1)^2 pixels around it,
  // r = Tracking.depthEdgeRadius, and has no hole there. At depth edges and holes the
  // colour and depth images disagree by a pixel or more (registration, the depth frame's
  // time offset during fast motion), so such a keypoint's depth may belong to the other
  // side of the edge; it is used as a monocular observation instead. Tolerance 0 = off.
  int depth_edge_radius = 2;
  double depth_edge_tolerance = 0.05;
  // Tracking.farDepth: 1 = use every depth reading (ORB-SLAM2's RGB-D tracking and BA);
  // 0 = depth beyond the close threshold (ThDepth baselines) is not used: such keypoints are
  // monocular observations. A structured-light sensor's far depth is noisy and warped; on the
  // fr1_rpy chunks 0 halves the spread over feature-count perturbations but costs accuracy
  // on synthetic data and on tum_fr1_rpy_150_400 (README, "Point core on real data").
  int far_depth = 1;
  // Tracking.depthTimeCompensation: 1 = the depth image is read where the keypoint was at the
  // depth image's own timestamp. A Kinect's depth and colour frames are not simultaneous (TUM
  // fr1: 0-20 ms apart), and at 1 rad/s a 15 ms offset moves the image by ~8 px, so a keypoint
  // would take the depth of a neighbouring surface. The camera motion over the offset is the
  // constant-velocity model's; depth-time and colour-time points are related by it (README,
  // "Point core on real data"). 0 = the depth pixel under the keypoint (ORB-SLAM2).
  int depth_time_compensation = 0;
  // Tracking.rollingShutterReadout: time (s) from the colour image's first row to its last.
  // Keypoints are moved to the middle row's time by the motion model's rotation and translation (see
  // tracking/rolling_shutter.h). The default is the Kinect v1 colour camera's (README, "Point
  // core on real data"); 0 = global shutter (ORB-SLAM2; voom synth writes its --readout, 0 by default).
  double rolling_shutter_readout = 0.02;
  // Tracking.shutterRateSigma: > 0 = the rotation rate behind the shear is solved from the
  // frame's own matches (after the first pose and again after the local map's) with the pose
  // interval's rate as a prior of this sigma, rad/s (tracking/rolling_shutter.h). 0 = the pose
  // interval's rate itself. With rotation only in the shear, 0.03 lowered the real medians by
  // 7-17%: the matches' rate absorbed the translation's share. With the translation modelled
  // (Tracking.shutterTranslation) 0 has the same medians and lower worst runs on every real
  // chunk, and no extra pose solve (README, "Point core on real data").
  double shutter_rate_sigma = 0;
  // Tracking.shutterTranslation: 1 = the shear also takes the camera's translation over the
  // readout (the motion model's translational rate, for keypoints with depth); 0 = rotation
  // only (tracking/rolling_shutter.h).
  int shutter_translation = 1;
  // Tracking.descriptorFallback: 1 = when the motion model's projection search leaves fewer
  // inliers than Tracking.minTracked (a turn the constant-velocity prediction misses: a sudden
  // pan, a low frame rate), the last frame's points are also matched by descriptor alone, without
  // a window, and the frame keeps whichever search tracks more points; 0 = the motion model's
  // result, the reference keyframe only if it fails (ORB-SLAM2). README, "Point core on real data".
  int descriptor_fallback = 1;
  // Tracking.confirmSnapByMap: 1 = a frame takes the pose its objects' old points agree on (instead
  // of its own, when that explains fewer than half of them) only when the map around those points
  // matches the frame significantly better at their pose than at its own (OldMapVote,
  // tracking/projection_match.h), as mapping's drift corrections must. 0 = the objects' points
  // decide alone. Off by default: unlike the corrections', the snaps' vote does not tell the right
  // from the wrong ones (README, session 21: it confirms 13 of 23 snaps that helped, 4 of 12 that
  // hurt), and the real medians move by no more than their noise.
  int confirm_snap_by_map = 0;
  // Tracking.mapDriftByMajority: 1 = with mapping to correct drift (objects full), the objects'
  // old points show the map's drift, not the frame's, as soon as most of them are unseen by the
  // last keyframe: the frame keeps its pose and asks for a keyframe, whose correction mapping
  // checks against the old map, instead of snapping. 0 = only when none of them is seen by the
  // last keyframe. Off by default: on the 0_150 ping-pong it lowers F's mean 0.91x (7 runs
  // better, 3 worse), but on the chunks the snaps it removes were right ones (7 runs worse by
  // 0.1-0.6 mm, 1 better), and the 0_400 ping-pong is not measured yet (README, session 21).
  int map_drift_by_majority = 0;

  template <class V> void Visit(V&& v) {
    v("Tracking.matchThHigh", match_threshold_high, false);
    v("Tracking.matchThLow", match_threshold_low, false);
    v("Tracking.ratioFrame", ratio_frame, false);
    v("Tracking.ratioLocalMap", ratio_local_map, false);
    v("Tracking.chi2Mono", chi2_mono, false);
    v("Tracking.chi2Stereo", chi2_stereo, false);
    v("Tracking.minTracked", min_tracked_points, false);
    v("Tracking.maxFrames", max_frames_between_keyframes, false);
    v("Tracking.disparitySigma", disparity_sigma, false);
    v("Tracking.depthEdgeRadius", depth_edge_radius, false);
    v("Tracking.depthEdgeTolerance", depth_edge_tolerance, false);
    v("Tracking.farDepth", far_depth, false);
    v("Tracking.depthTimeCompensation", depth_time_compensation, false);
    v("Tracking.rollingShutterReadout", rolling_shutter_readout, false);
    v("Tracking.shutterRateSigma", shutter_rate_sigma, false);
    v("Tracking.shutterTranslation", shutter_translation, false);
    v("Tracking.descriptorFallback", descriptor_fallback, false);
    v("Tracking.confirmSnapByMap", confirm_snap_by_map, false);
    v("Tracking.mapDriftByMajority", map_drift_by_majority, false);
  }
};

// Local mapping and bundle adjustment.
struct MappingOptions {
  int ba_iterations_first = 5;    // Mapping.baIterationsFirst: before dropping outliers
  int ba_iterations_second = 10;  // Mapping.baIterationsSecond: after dropping outliers
  int covisible_keyframes = 10;   // Mapping.covisibleKeyframes: neighbours for triangulation/fusion (ORB-SLAM2 RGB-D: 10)
  double keyframe_redundancy = 0.9;  // Mapping.keyframeRedundancy: cull above this fraction
  // Mapping.bundleAdjustmentLag: in the deterministic modes (sequential, lockstep), a keyframe's
  // local BA is solved on a copy while tracking goes on, and its result is applied before
  // tracking the frame this many frames after the keyframe's (or before the next keyframe,
  // whichever comes first). 1 = before the very next frame. 2: the solve overlaps one frame's
  // tracking; medians and spread on the real chunks as with 1 (README, point core speed).
  int bundle_adjustment_lag = 2;
  // Mapping.fuseCorrectedWindow: after an object-verified drift correction, fuse the corrected
  // keyframes with the old map's points there (the two copies of the place become one).
  int fuse_corrected_window = 1;
  // Mapping.confirmCorrectionByOldMap: an object-verified drift correction goes ahead only when
  // the old map around the place matches the keyframe significantly better at the corrected pose
  // than at its own (OldMapVote, projection_fusion.h; 0 = the objects' points decide alone).
  int confirm_correction_by_old_map = 1;

  template <class V> void Visit(V&& v) {
    v("Mapping.baIterationsFirst", ba_iterations_first, false);
    v("Mapping.baIterationsSecond", ba_iterations_second, false);
    v("Mapping.covisibleKeyframes", covisible_keyframes, false);
    v("Mapping.keyframeRedundancy", keyframe_redundancy, false);
    v("Mapping.bundleAdjustmentLag", bundle_adjustment_lag, false);
    v("Mapping.fuseCorrectedWindow", fuse_corrected_window, false);
    v("Mapping.confirmCorrectionByOldMap", confirm_correction_by_old_map, false);
  }
};

// Object landmarks (voom keys; values from the VOOM release and DESIGN.md).
struct ObjectOptions {
  std::string mode = "full";          // Objects.mode: off | odometry | mapping | full
  std::string association = "da4";    // Objects.association: da1 | da2 | da3 | da4
  std::string observation = "m2";     // Objects.observation: m1 (box-inscribed) | m2 (contour ellipse)
  double min_score = 0.2;             // Objects.minScore
  double min_box_area = 300.0;        // Objects.minBoxArea: px^2
  double max_box_area_fraction = 0.5; // Objects.maxBoxAreaFraction: of the image area
  double duplicate_iou_same = 0.3;    // Objects.duplicateIouSame: drop duplicates of one category
  double duplicate_iou_other = 0.6;   // Objects.duplicateIouOther: drop duplicates across categories
  double iou_threshold = 0.3;         // Objects.iouThreshold: DA1-DA3
  double nwd_constant = 10.0;         // Objects.nwdConstant: C in exp(-W2 / C), pixels
  double nwd_threshold = 0.005;       // Objects.nwdThreshold: DA4 acceptance
  int min_points_new_object = 5;      // Objects.minPointsNew: map points inside a detection to create
  int cull_min_keyframes = 2;         // Objects.cullMinKeyframes: objects seen in <= this many keyframes...
  int cull_after_keyframes = 5;       // Objects.cullAfterKeyframes: ...are culled this many keyframes later
  // Objects.borderMargin: a box within this many pixels of the image border is truncated:
  // it is associated (identity, category votes) but neither creates an object nor enters
  // the W2 refinement, whose full-outline ellipse it does not show.
  double border_margin = 5.0;

  template <class V> void Visit(V&& v) {
    v("Objects.mode", mode, false);
    v("Objects.association", association, false);
    v("Objects.observation", observation, false);
    v("Objects.minScore", min_score, false);
    v("Objects.minBoxArea", min_box_area, false);
    v("Objects.maxBoxAreaFraction", max_box_area_fraction, false);
    v("Objects.duplicateIouSame", duplicate_iou_same, false);
    v("Objects.duplicateIouOther", duplicate_iou_other, false);
    v("Objects.iouThreshold", iou_threshold, false);
    v("Objects.nwdConstant", nwd_constant, false);
    v("Objects.nwdThreshold", nwd_threshold, false);
    v("Objects.minPointsNew", min_points_new_object, false);
    v("Objects.cullMinKeyframes", cull_min_keyframes, false);
    v("Objects.cullAfterKeyframes", cull_after_keyframes, false);
    v("Objects.borderMargin", border_margin, false);
  }
};

struct SystemConfig {
  PinholeCamera camera;           // Camera.fx/fy/cx/cy/k1/k2/p1/p2/k3/width/height (required)
  double fps = 30.0;              // Camera.fps
  int rgb = 1;                    // Camera.RGB: 1 = colour images are stored RGB, 0 = BGR
  double bf = 40.0;               // Camera.bf: virtual stereo baseline times fx (m px)
  double th_depth = 40.0;         // ThDepth: "close" points have z < ThDepth * bf / fx
  double depth_map_factor = 5000; // DepthMapFactor: 16-bit depth value per metre
  OrbOptions orb;
  TrackingOptions tracking;
  MappingOptions mapping;
  ObjectOptions objects;

  std::string source = "<defaults>";  // file the config was loaded from, for messages

  // Loads an OpenCV-YAML camera file. Throws ConfigError naming the file and key.
  static SystemConfig Load(const std::string& path);
  // Overrides one key from a string value (command line). Throws ConfigError.
  void Set(const std::string& key, const std::string& value);
  // Validates every option; throws ConfigError naming the source and the key.
  void Check() const;
  // Writes the config as a camera file that Load reads back.
  void Save(const std::string& path) const;
  // Close-point depth threshold in metres: ThDepth * bf / fx.
  double CloseDepth() const { return th_depth * bf / camera.fx; }
  int MaxFramesBetweenKeyframes() const;

  template <class V> void Visit(V&& v) {
    v("Camera.fx", camera.fx, true);
    v("Camera.fy", camera.fy, true);
    v("Camera.cx", camera.cx, true);
    v("Camera.cy", camera.cy, true);
    v("Camera.k1", camera.k1, true);
    v("Camera.k2", camera.k2, true);
    v("Camera.p1", camera.p1, true);
    v("Camera.p2", camera.p2, true);
    v("Camera.k3", camera.k3, false);
    v("Camera.width", camera.width, true);
    v("Camera.height", camera.height, true);
    v("Camera.fps", fps, false);
    v("Camera.RGB", rgb, false);
    v("Camera.bf", bf, false);
    v("ThDepth", th_depth, false);
    v("DepthMapFactor", depth_map_factor, false);
    orb.Visit(v);
    tracking.Visit(v);
    mapping.Visit(v);
    objects.Visit(v);
  }
};

}  // namespace voom
