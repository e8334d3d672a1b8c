#include "voom/tracking/tracker.h"

#include "voom/tracking/rigid_consensus.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <unordered_set>

#include <opencv2/calib3d.hpp>
#include <spdlog/spdlog.h>

#include "voom/features/orb_matcher.h"
#include "voom/tracking/rolling_shutter.h"

namespace voom {

namespace {
constexpr int kMinInitialDepthPoints = 500;  // ORB-SLAM2 stereo/RGB-D initialisation
constexpr float kFrameToFrameRadius = 7.0f;  // ORB-SLAM2 th for stereo/RGB-D
constexpr float kLocalMapRadius = 3.0f;      // th for RGB-D local map search
constexpr int kMinFrameToFrameMatches = 20;
constexpr int kMinPoseMatches = 10;
constexpr float kDescriptorRatio = 0.7f;     // window-free descriptor searches (ORB-SLAM2 reference keyframe)
constexpr int kMaxObjectLocalKeyframes = 10;
// Object-guided matches needed to tell drift (as many as mapping's fusion needs to fuse).
constexpr size_t kMapVoteSecondNeighbours = 5;  // as mapping's vote (ORB-SLAM2's second neighbours of fusion)
constexpr int kMinDriftEvidence = 15;  // as many as one keyframe's best covisibles
}  // namespace

Tracker::Tracker(const SystemConfig& config, Map& map, StageTimer& timer)
    : config_(config), camera_(config.camera), pinhole_(config.camera.Undistorted()),
      intrinsics_(ProjectionIntrinsics::From(config.camera, config.bf, config.tracking.disparity_sigma)),
      pose_options_(PoseOptimizerOptions::FromTracking(config.tracking)),
      projection_params_(ProjectionFusionParams::FromTracking(pinhole_, intrinsics_, config.tracking)), map_(map),
      timer_(timer),
      extractor_(config.camera, config) {}

std::array<uint8_t, 3> Tracker::ColorAt(const Frame& frame, size_t i) const {
  const cv::KeyPoint& kp = frame.features.keypoints[i];
  const int x = std::clamp(int(std::lround(kp.pt.x)), 0, frame.color.cols - 1);
  const int y = std::clamp(int(std::lround(kp.pt.y)), 0, frame.color.rows - 1);
  const cv::Vec3b bgr = frame.color.at<cv::Vec3b>(y, x);
  return {bgr[2], bgr[1], bgr[0]};
}

TrackState Tracker::Track(double timestamp, const cv::Mat& color, const cv::Mat& depth,
                          const std::string& rgb_path, const std::string& depth_path,
                          std::optional<FrameFeatures> features, double extraction_ms, double depth_timestamp) {
  Frame frame;
  frame.id = next_frame_id_++;
  frame.timestamp = timestamp;
  frame.color = color;
  frame.depth = depth;
  if (features) {
    frame.features = std::move(*features);
  } else {
    const auto start = std::chrono::steady_clock::now();
    frame.features = extractor_.Extract(ToGray(color, false), depth);
    extraction_ms = MillisecondsSince(start);
  }
  extraction_ms += CompensateDepthTime(frame, depth_timestamp);
  CompensateRollingShutter(frame);
  frame.ResetMatches();
  timer_.Add("extraction", extraction_ms);

  auto track_start = std::chrono::steady_clock::now();
  created_keyframe_ = nullptr;
  object_points_.clear();  // this frame's associations only (relocalisation makes none)
  object_matches_.clear();
  just_relocalised_ = false;
  std::unique_lock<std::mutex> lock(map_.mutex());
  if (map_.num_world_corrections() != world_corrections_seen_) {
    // Mapping moved the recent map (and the keyframes of the last frame) onto the old one:
    // the last frame moves with it, so the motion model predicts in the corrected world.
    const Rigid3 delta = map_.world_corrections() * world_correction_seen_.Inverse();
    if (last_frame_.has_pose) last_frame_.cam_from_world = last_frame_.cam_from_world * delta.Inverse();
    world_correction_seen_ = map_.world_corrections();
    world_corrections_seen_ = map_.num_world_corrections();
  }
  bool ok = false;
  if (state_ == TrackState::kNotInitialised) {
    ok = Initialise(frame);
    if (ok) {
      state_ = TrackState::kOk;
      created_keyframe_ = last_keyframe_;
      created_keyframe_->rgb_path = rgb_path;
      created_keyframe_->depth_path = depth_path;
    }
  } else {
    if (state_ == TrackState::kOk) {
      if (velocity_valid_ && frame.id > last_relocalisation_frame_id_ + 2) {
        ok = TrackWithMotionModel(frame);
        // A turn the constant-velocity prediction misses (a sudden pan, motion blur, a low frame
        // rate) leaves few matches in the projection windows, fewer than a tracked frame needs:
        // then the last frame's points are also matched by descriptor alone.
        if (config_.tracking.descriptor_fallback == 1 && (!ok || frame.NumMatches() < config_.tracking.min_tracked_points)) {
          ok = TrackLastFrameByDescriptor(frame, ok);
        }
        if (!ok) ok = TrackReferenceKeyframe(frame);
      } else {
        ok = TrackReferenceKeyframe(frame);
      }
    } else {
      ok = Relocalise(frame);
      if (ok) {
        just_relocalised_ = true;
        ++num_relocalisations_;
        last_relocalisation_frame_id_ = frame.id;
      }
    }
    frame.reference_keyframe = reference_keyframe_;
    const int initial_matches = ok ? frame.NumMatches() : 0;
    if (ok) RefineRollingShutter(frame, false);
    if (ok) ok = TrackLocalMap(frame);
    if (spdlog::should_log(spdlog::level::debug)) {
      const Eigen::Vector3d c = frame.cam_from_world.Inverse().translation();
      spdlog::debug("frame {}: initial {} matches, local map {} inliers ({} local keyframes, {} local points) at {:.4f} {:.4f} {:.4f}",
                    frame.id, initial_matches, matches_inliers_, local_keyframes_.size(), local_points_.size(), c.x(),
                    c.y(), c.z());
    }
    state_ = ok ? TrackState::kOk : TrackState::kLost;
    if (ok) {
      if (last_frame_.has_pose) {
        velocity_ = frame.cam_from_world * last_frame_.cam_from_world.Inverse();
        velocity_interval_ = frame.timestamp - last_frame_.timestamp;
        if (!velocity_valid_ && !initial_keyframe_checked_) {
          initial_keyframe_checked_ = true;
          CorrectInitialKeyframe(frame);
        }
        velocity_valid_ = true;
      }
      for (size_t i = 0; i < frame.points.size(); ++i) {
        if (frame.points[i] && frame.outliers[i]) {
          frame.points[i] = nullptr;
          frame.outliers[i] = false;
        }
      }
      if (NeedNewKeyframe(frame)) {
        CreateNewKeyframe(frame);
        const Eigen::Vector3d c = created_keyframe_->CameraCenter();
        spdlog::debug("frame {}: new keyframe {} at {:.4f} {:.4f} {:.4f}", frame.id, created_keyframe_->id, c.x(), c.y(),
                      c.z());
        created_keyframe_->rgb_path = rgb_path;
        created_keyframe_->depth_path = depth_path;
      }
    } else {
      velocity_valid_ = false;
      frame.has_pose = false;
    }
  }
  if (ok && frame.has_pose) {
    Keyframe* reference = frame.reference_keyframe ? frame.reference_keyframe : reference_keyframe_;
    records_.push_back({timestamp, reference, frame.cam_from_world * reference->WorldFromCam(), rgb_path, depth_path});
  }
  if (created_keyframe_ && object_guide_) object_guide_->OnKeyframe(created_keyframe_, frame);
  lock.unlock();
  const double tracking_ms = MillisecondsSince(track_start);
  timer_.Add("tracking", tracking_ms);
  timer_.Add("frame", extraction_ms + tracking_ms);
  if (created_keyframe_ && sink_) sink_->InsertKeyframe(created_keyframe_);
  // The last frame keeps no images: only its features, pose and matches are reused.
  frame.color.release();
  frame.depth.release();
  last_frame_ = std::move(frame);
  return just_relocalised_ ? TrackState::kRelocalised : state_;
}

double Tracker::CompensateDepthTime(Frame& frame, double depth_timestamp) {
  if (config_.tracking.depth_time_compensation == 0 || frame.depth.empty() || !velocity_valid_ ||
      !std::isfinite(depth_timestamp) || !(velocity_interval_ > 0)) {
    return 0.0;
  }
  const double offset = depth_timestamp - frame.timestamp;
  if (std::abs(offset) < 1e-4) return 0.0;  // simultaneous (synthetic data, synchronised sensors)
  // Constant velocity: the camera at depth time from the camera at colour time is the
  // velocity scaled to the offset (a fraction of the frame interval, at most one interval).
  const double fraction = std::clamp(offset / velocity_interval_, -1.0, 1.0);
  const Rigid3 depth_from_color = Rigid3::Exp(fraction * velocity_.Log());
  const auto start = std::chrono::steady_clock::now();
  extractor_.AttachDepth(&frame.features, frame.depth, &depth_from_color);
  return MillisecondsSince(start);
}

void Tracker::CompensateRollingShutter(Frame& frame) {
  if (!(config_.tracking.rolling_shutter_readout > 0) || !velocity_valid_ || !(velocity_interval_ > 0)) return;
  // The motion model's rotation rate stands for the frame's (constant velocity).
  MoveToMiddleRow(frame, ShutterRate(velocity_, velocity_interval_));
}

Vector6d Tracker::ShutterRate(const Rigid3& cam_from_previous, double interval) const {
  Vector6d rate = cam_from_previous.Log() / interval;
  if (config_.tracking.shutter_translation == 0) rate.tail<3>().setZero();
  return rate;
}

void Tracker::MoveToMiddleRow(Frame& frame, const Vector6d& rate) const {
  FrameFeatures& f = frame.features;
  if (frame.as_detected.empty()) {
    frame.as_detected.reserve(f.size());
    for (const cv::KeyPoint& k : f.keypoints_undistorted) frame.as_detected.push_back(k.pt);
  }
  const RollingShutter shutter{rate.head<3>(), config_.tracking.rolling_shutter_readout, double(camera_.height),
                               rate.tail<3>()};
  for (size_t i = 0; i < f.size(); ++i) {
    const cv::Point2f& d = frame.as_detected[i];
    const Eigen::Vector2d q =
        shutter.ToMiddleRow(pinhole_, f.keypoints[i].pt.y, Eigen::Vector2d(d.x, d.y), std::max(0.0f, f.depth[i]));
    cv::Point2f& p = f.keypoints_undistorted[i].pt;
    p = cv::Point2f(float(q.x()), float(q.y()));
    if (f.depth[i] > 0) f.u_right[i] = p.x - f.bf / f.depth[i];
  }
  f.grid = FeatureGrid(f.bounds, f.keypoints_undistorted);
  frame.shutter_omega = rate.head<3>();
}

void Tracker::RefineRollingShutter(Frame& frame, bool after_local_map) {
  const double readout = config_.tracking.rolling_shutter_readout;
  const double interval = frame.timestamp - last_frame_.timestamp;
  const bool from_matches = config_.tracking.shutter_rate_sigma > 0;
  if (!(readout > 0) || !last_frame_.has_pose || !(interval > 0) || (after_local_map && !from_matches)) return;
  // The motion model's rate is the previous interval's; while the camera speeds up or slows
  // down the frame's own pose gives a better one (the rate half an interval ago instead of
  // one and a half). Optionally (Tracking.shutterRateSigma > 0) the rate the shear of the
  // frame's own matches shows, with that interval's rate as its prior, solved after the first
  // pose and again after the local map's: it paid while the shear had no translation (a pose
  // that traded rotation against translation under a wrong shear gives an interval rate that
  // confirms it), not since (README, "Point core on real data"). Re-shear and re-solve
  // only when the keypoints at the image's top and bottom rows would move by more than half
  // a pixel.
  Vector6d rate = ShutterRate(frame.cam_from_world * last_frame_.cam_from_world.Inverse(), interval);
  if (from_matches) rate.head<3>() = ShutterRateFromMatches(frame, rate.head<3>(), rate.tail<3>());
  const double edge_shift_px =
      0.5 * readout * (rate.head<3>() - frame.shutter_omega).norm() * std::max(pinhole_.fx, pinhole_.fy);
  if (edge_shift_px < 0.5) return;
  MoveToMiddleRow(frame, rate);
  // The pose is already close and its outliers are gone: one robust round and one plain
  // round, each warm-started, instead of ORB-SLAM2's four restarts.
  PoseOptimizerOptions refine = pose_options_;
  refine.num_rounds = 2;
  refine.robust_rounds = 1;
  refine.restart_each_round = false;
  OptimizeFramePose(frame, refine);
  // Before the local-map search its outliers go; after it TrackLocalMap counts them.
  if (!after_local_map) DiscardOutliers(frame);
}

Eigen::Vector3d Tracker::ShutterRateFromMatches(const Frame& frame, const Eigen::Vector3d& prior,
                                                const Eigen::Vector3d& velocity) const {
  const FrameFeatures& f = frame.features;
  std::vector<ShutterMatch> matches;
  matches.reserve(frame.points.size());
  for (size_t i = 0; i < frame.points.size(); ++i) {
    const MapPoint* p = frame.points[i];
    if (!p || frame.outliers[i]) continue;
    ShutterMatch m;
    const cv::Point2f d = frame.as_detected.empty() ? f.keypoints_undistorted[i].pt : frame.as_detected[i];
    m.detected = Eigen::Vector2d(d.x, d.y);
    m.row = f.keypoints[i].pt.y;
    m.point_cam = frame.cam_from_world * p->position;
    m.inv_sigma2 = f.scales.inv_level_sigma2[size_t(f.keypoints_undistorted[i].octave)];
    matches.push_back(m);
  }
  return EstimateRotationRate(pinhole_, config_.tracking.rolling_shutter_readout, double(camera_.height), matches,
                              prior, config_.tracking.shutter_rate_sigma, velocity)
      .omega;
}

bool Tracker::CorrectInitialKeyframe(Frame& frame) {
  Keyframe* initial = reference_keyframe_;
  if (!(config_.tracking.rolling_shutter_readout > 0) || map_.NumKeyframes() != 1 || !initial ||
      (sink_ && !sink_->Idle())) {
    return false;
  }
  // The first keyframe was made before any motion was known, so its keypoints (and the
  // points back-projected from them) still carry the shear of the readout. The first
  // velocity is the best estimate of the rotation rate at the start: move the keypoints to the
  // middle row's time, re-place the points the keyframe created, and re-solve this frame's
  // pose from its own corrected keypoints.
  Frame initial_frame;
  initial_frame.features = std::move(initial->features);
  MoveToMiddleRow(initial_frame, ShutterRate(velocity_, velocity_interval_));
  initial->features = std::move(initial_frame.features);
  const FrameFeatures& f = initial->features;
  const Rigid3 world_from_cam = initial->WorldFromCam();
  for (size_t i = 0; i < f.size(); ++i) {
    MapPoint* p = initial->points[i];
    if (!p || p->bad || p->first_keyframe_id != initial->id || !f.HasDepth(i)) continue;
    p->position = world_from_cam * f.UnprojectKeypoint(i, pinhole_);
    p->UpdateNormalAndDepth();
  }
  MoveToMiddleRow(frame, ShutterRate(velocity_, velocity_interval_));
  matches_inliers_ = OptimizeFramePose(frame);
  velocity_ = frame.cam_from_world * last_frame_.cam_from_world.Inverse();
  return true;
}

bool Tracker::Initialise(Frame& frame) {
  int with_depth = 0;
  for (size_t i = 0; i < frame.features.size(); ++i) with_depth += frame.features.HasDepth(i) ? 1 : 0;
  if (with_depth < kMinInitialDepthPoints) return false;
  frame.cam_from_world = Rigid3::Identity();
  frame.has_pose = true;
  Keyframe* keyframe = map_.AddKeyframe(frame.id, frame.timestamp, frame.features, frame.cam_from_world);
  CreatePointsFromDepth(keyframe, frame, true);
  reference_keyframe_ = last_keyframe_ = keyframe;
  last_keyframe_frame_id_ = frame.id;
  frame.reference_keyframe = keyframe;
  local_keyframes_ = {keyframe};
  spdlog::info("map initialised with {} points", map_.NumPoints());
  return true;
}

void Tracker::CreatePointsFromDepth(Keyframe* keyframe, Frame& frame, bool initial) {
  const FrameFeatures& f = keyframe->features;
  const Rigid3 world_from_cam = keyframe->WorldFromCam();
  std::vector<std::pair<float, size_t>> by_depth;
  for (size_t i = 0; i < f.size(); ++i) {
    if (f.HasDepth(i)) by_depth.emplace_back(f.depth[i], i);
  }
  std::sort(by_depth.begin(), by_depth.end());
  int created_or_kept = 0;
  for (const auto& [z, i] : by_depth) {
    MapPoint* existing = frame.points[i];
    const bool usable = existing && !existing->bad && !existing->observations.empty();
    if (!usable) {
      MapPoint* point = map_.AddPoint(world_from_cam * f.UnprojectKeypoint(i, pinhole_), keyframe, frame.id);
      point->color = ColorAt(frame, i);
      point->AddObservation(keyframe, int(i));
      keyframe->AddPoint(point, int(i));
      point->ComputeDistinctiveDescriptor();
      point->UpdateNormalAndDepth();
      frame.points[i] = point;
      frame.outliers[i] = false;
    }
    ++created_or_kept;
    // All points in the first keyframe; later the close ones, at least the 100 nearest.
    if (!initial && z > f.close_depth && created_or_kept > 100) break;
  }
}

int Tracker::OptimizeFramePose(Frame& frame) { return OptimizeFramePose(frame, pose_options_); }

int Tracker::OptimizeFramePose(Frame& frame, const PoseOptimizerOptions& options) {
  std::vector<PoseObservation> observations;
  std::vector<size_t> index;
  const FrameFeatures& f = frame.features;
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (!p) continue;
    PoseObservation o;
    o.point_world = p->position;
    o.pixel = {f.keypoints_undistorted[i].pt.x, f.keypoints_undistorted[i].pt.y};
    o.u_right = f.HasDepth(i) ? f.u_right[i] : -1.0;
    if (f.HasDepth(i) && o.u_right < 0) o.u_right = -1.0;  // off-image right coordinate: mono
    o.inv_sigma2 = f.scales.inv_level_sigma2[size_t(f.keypoints_undistorted[i].octave)];
    observations.push_back(o);
    index.push_back(i);
  }
  const auto result = OptimizePose(frame.cam_from_world, intrinsics_, observations, options);
  if (result.optimized) frame.cam_from_world = result.cam_from_world;
  frame.has_pose = true;
  for (size_t k = 0; k < index.size(); ++k) frame.outliers[index[k]] = observations[k].outlier;
  return result.num_inliers;
}

int Tracker::DiscardOutliers(Frame& frame) {
  int in_map = 0;
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (!p) continue;
    if (frame.outliers[i]) {
      frame.points[i] = nullptr;
      frame.outliers[i] = false;
      p->track_in_view = false;
      p->last_frame_seen = frame.id;
    } else if (!p->observations.empty()) {
      ++in_map;
    }
  }
  return in_map;
}

int Tracker::SearchLastFrameByProjection(Frame& frame, float radius) {
  const Frame& last = last_frame_;
  const Rigid3& cam_from_world = frame.cam_from_world;
  // Forward / backward motion narrows the searched levels (ORB-SLAM2).
  const Eigen::Vector3d last_in_current = (cam_from_world * last.cam_from_world.Inverse()).translation();
  const double baseline = config_.bf / config_.camera.fx;
  const bool forward = last_in_current.z() > baseline;
  const bool backward = -last_in_current.z() > baseline;
  std::vector<ProjectionCandidate> candidates;
  std::vector<MapPoint*> sources;
  for (size_t i = 0; i < last.points.size(); ++i) {
    MapPoint* p = last.points[i];
    if (!p || last.outliers[i] || p->bad) continue;
    const Eigen::Vector3d pc = cam_from_world * p->position;
    if (pc.z() <= 0) continue;
    ProjectionCandidate c;
    const Eigen::Vector2d uv = pinhole_.ProjectUndistorted(pc);
    c.u = float(uv.x());
    c.v = float(uv.y());
    if (!frame.features.bounds.Contains(c.u, c.v)) continue;
    const int last_level = last.features.keypoints_undistorted[i].octave;
    c.has_right = true;
    c.u_right = float(c.u - config_.bf / pc.z());
    c.level = last_level;
    c.radius_factor = radius;
    if (forward) {
      c.min_level = last_level;
    } else if (backward) {
      c.max_level = last_level;
    } else {
      c.min_level = std::max(0, last_level - 1);
      c.max_level = last_level + 1;
    }
    c.angle = last.features.keypoints_undistorted[i].angle;
    c.descriptor = p->descriptor;
    candidates.push_back(c);
    sources.push_back(p);
  }
  return AssignProjectionMatches(frame, candidates, sources, ProjectionSearchOptions::FrameToFrame(config_.tracking));
}

int Tracker::AssignProjectionMatches(Frame& frame, const std::vector<ProjectionCandidate>& candidates,
                                     const std::vector<MapPoint*>& sources, const ProjectionSearchOptions& options) {
  std::vector<bool> taken(frame.features.size(), false);
  for (size_t i = 0; i < frame.points.size(); ++i) taken[i] = frame.points[i] != nullptr;
  const auto matches = SearchByProjection(frame.features, candidates, options, &taken);
  int n = 0;
  for (size_t k = 0; k < matches.size(); ++k) {
    if (matches[k] < 0) continue;
    frame.points[size_t(matches[k])] = sources[k];
    frame.outliers[size_t(matches[k])] = false;
    ++n;
  }
  return n;
}

Rigid3 Tracker::MotionModelPrediction() const { return velocity_ * last_frame_.cam_from_world; }

bool Tracker::TrackWithMotionModel(Frame& frame) { return TrackLastFrameFrom(frame, MotionModelPrediction()); }

std::vector<int> Tracker::MatchMapPointsByDescriptor(const Frame& frame, const FrameFeatures& source,
                                                     const std::vector<MapPoint*>& source_points,
                                                     const std::vector<bool>* source_outliers, float ratio) const {
  std::vector<bool> train_mask(source.size(), false);
  for (size_t i = 0; i < source_points.size(); ++i) {
    train_mask[i] = source_points[i] && !source_points[i]->bad && !(source_outliers && (*source_outliers)[i]);
  }
  DescriptorSearchOptions options;
  options.max_distance = config_.tracking.match_threshold_low;
  options.ratio = ratio;
  return SearchByDescriptor(frame.features, source, options, nullptr, &train_mask);
}

void Tracker::AssignDescriptorMatches(Frame& frame, const FrameFeatures& source,
                                      const std::vector<MapPoint*>& source_points,
                                      const std::vector<bool>* source_outliers) const {
  const auto matches = MatchMapPointsByDescriptor(frame, source, source_points, source_outliers, kDescriptorRatio);
  for (size_t i = 0; i < matches.size(); ++i) {
    if (matches[i] >= 0) frame.points[i] = source_points[size_t(matches[i])];
  }
}

bool Tracker::TrackLastFrameFrom(Frame& frame, const Rigid3& predicted) {
  frame.cam_from_world = predicted;
  frame.has_pose = true;
  frame.ResetMatches();
  int matches = SearchLastFrameByProjection(frame, kFrameToFrameRadius);
  if (matches < kMinFrameToFrameMatches) {
    frame.ResetMatches();
    matches = SearchLastFrameByProjection(frame, 2 * kFrameToFrameRadius);
  }
  AddObjectGuidedMatches(frame);
  if (frame.NumMatches() < kMinFrameToFrameMatches) return false;
  OptimizeFramePose(frame);
  return DiscardOutliers(frame) >= kMinPoseMatches;
}

Tracker::MatchState Tracker::SaveMatchState(const Frame& frame) const {
  return {frame.cam_from_world, frame.has_pose,  frame.points,   frame.outliers,
          frame.guided,         frame.object_drift, object_matches_, object_points_};
}

void Tracker::RestoreMatchState(Frame& frame, MatchState state) {
  frame.cam_from_world = state.cam_from_world;
  frame.has_pose = state.has_pose;
  frame.points = std::move(state.points);
  frame.outliers = std::move(state.outliers);
  frame.guided = std::move(state.guided);
  frame.object_drift = state.object_drift;
  object_matches_ = std::move(state.object_matches);
  object_points_ = std::move(state.object_points);
}

bool Tracker::TrackLastFrameByDescriptor(Frame& frame, bool motion_model_ok) {
  const int motion_model_inliers = motion_model_ok ? frame.NumMatches() : -1;
  MatchState motion_model = SaveMatchState(frame);
  // The last frame's tracked points, matched to every keypoint by descriptor (no window), from
  // the motion model's pose: the pose optimisation then takes a rotation it predicted a few
  // degrees wrong.
  frame.cam_from_world = MotionModelPrediction();
  frame.has_pose = true;
  frame.ResetMatches();
  const Frame& last = last_frame_;
  AssignDescriptorMatches(frame, last.features, last.points, &last.outliers);
  AddObjectGuidedMatches(frame);
  bool ok = false;
  if (frame.NumMatches() >= kMinFrameToFrameMatches) {
    OptimizeFramePose(frame);
    ok = DiscardOutliers(frame) >= kMinPoseMatches;
  }
  const int descriptor_inliers = ok ? frame.NumMatches() : -1;
  // The descriptor matches only predict the pose: the projection search is redone from it, so
  // the two attempts are counted by the same search. Taken by their own count, a few wrong
  // window-free matches that agree on a wrong pose won against a weak but right motion model
  // (every third frame: poses 8 cm off).
  if (ok) ok = TrackLastFrameFrom(frame, frame.cam_from_world);
  spdlog::debug("frame {}: motion model {} inliers, descriptor search {}, projection search from its pose {}", frame.id,
                motion_model_inliers, descriptor_inliers, ok ? frame.NumMatches() : -1);
  // The frame keeps whichever of the two tracks more points.
  if (ok && frame.NumMatches() > motion_model_inliers) {
    ++num_descriptor_recoveries_;
    return true;
  }
  RestoreMatchState(frame, std::move(motion_model));
  return motion_model_ok;
}

bool Tracker::TrackReferenceKeyframe(Frame& frame) {
  Keyframe* reference = reference_keyframe_;
  frame.ResetMatches();
  AssignDescriptorMatches(frame, reference->features, reference->points, nullptr);
  frame.cam_from_world = last_frame_.has_pose ? last_frame_.cam_from_world : reference->cam_from_world;
  frame.has_pose = true;
  AddObjectGuidedMatches(frame);
  if (frame.NumMatches() < 15) return false;
  OptimizeFramePose(frame);
  return DiscardOutliers(frame) >= kMinPoseMatches;
}

void Tracker::AddObjectGuidedMatches(Frame& frame) {
  object_points_.clear();
  if (!object_guide_) return;
  const auto sets = object_guide_->CandidatesFor(frame);
  if (sets.empty()) return;
  for (const auto& set : sets) object_points_.insert(object_points_.end(), set.points.begin(), set.points.end());
  // A map point is matched to at most one keypoint of a frame: skip the points the motion
  // model / reference keyframe search already matched, and those an earlier object took.
  std::unordered_set<const MapPoint*> matched;
  for (MapPoint* p : frame.points)
    if (p) matched.insert(p);
  std::vector<std::pair<int, MapPoint*>> offered;  // keypoint, old point
  std::vector<Descriptor> query, train;
  for (const auto& set : sets) {
    std::vector<int> free_keypoints;
    for (int i : set.keypoint_indices)
      if (!frame.points[size_t(i)]) free_keypoints.push_back(i);
    std::vector<MapPoint*> candidates;
    for (MapPoint* p : set.points)
      // Points the previous frame matched are the frame-to-frame search's: objects reach
      // further back.
      if (p && !p->bad && !matched.count(p) && p->last_frame_seen < frame.id - 1) candidates.push_back(p);
    if (free_keypoints.empty() || candidates.empty()) continue;
    query.clear();
    train.clear();
    for (int i : free_keypoints) query.push_back(frame.features.descriptors[size_t(i)]);
    for (MapPoint* p : candidates) train.push_back(p->descriptor);
    DescriptorSearchOptions options;
    options.max_distance = config_.tracking.match_threshold_low;
    options.ratio = 0.8f;
    options.check_orientation = false;
    const auto matches = SearchByDescriptor(query, {}, train, {}, options);
    for (size_t k = 0; k < matches.size(); ++k) {
      if (matches[k] < 0) continue;
      MapPoint* p = candidates[size_t(matches[k])];
      if (!matched.insert(p).second) continue;  // two objects offered the same point
      offered.push_back({free_keypoints[k], p});
    }
  }
  // Checked against the pose of the first optimisation (TrackLocalMap), not matched blindly.
  // Pulled in while the recent map has drifted, they would split the pose between the two
  // maps (bench/synth_revisit.sh: F 1.18x points only with them, 0.63x without; README, the
  // VOOM ablation).
  object_matches_ = std::move(offered);
  // Mapping fuses the objects' old points itself (object_point_fusion.h) and corrects the
  // drift of the recent map before it links them: in F their keyframes stay out of the
  // tracker's local map too.
  if (object_guide_->FusesInMapping()) object_points_.clear();
}

Tracker::ObjectPointCheck Tracker::CheckObjectPoints(const Frame& frame,
                                                     const std::vector<std::pair<int, MapPoint*>>& matches) const {
  ObjectPointCheck out;
  std::vector<PointPair> pairs;
  std::vector<size_t> match_of_pair;
  for (size_t m = 0; m < matches.size(); ++m) {
    const auto& [keypoint, p] = matches[m];
    if (!frame.features.HasDepth(size_t(keypoint))) continue;
    // Scored by age, as in mapping's object-guided fusion (object_point_fusion.h).
    const double age = last_keyframe_ ? double(std::max<int64_t>(1, last_keyframe_->id - p->first_keyframe_id)) : 1.0;
    pairs.push_back(MakePointPair(frame.features, size_t(keypoint), p->position, pinhole_, age));
    match_of_pair.push_back(m);
  }
  const PoseConsensus check(intrinsics_, PoseOptimizerOptions::FromTracking(config_.tracking));
  const auto to_matches = [&](const std::vector<size_t>& pair_indices) {
    std::vector<size_t> m;
    for (size_t i : pair_indices) m.push_back(match_of_pair[i]);
    return m;
  };
  if (pairs.size() >= size_t(kMinDriftEvidence)) {
    const RigidConsensus consensus = check.Find(pairs, 100, uint32_t(frame.id) * 2654435761u + 7u);
    if (consensus.inliers.size() >= size_t(kMinDriftEvidence) && consensus.inliers.size() * 10 >= pairs.size() * 3) {
      out.decided = true;
      out.cam_from_world = consensus.cam_from_world;
      out.consensus = to_matches(consensus.inliers);
      out.agreeing = to_matches(check.Agreeing(consensus, frame.cam_from_world, pairs));
      // Drift when the frame's pose explains fewer than half of them (as mapping's fusion decides).
      out.drift = 2 * out.agreeing.size() < out.consensus.size();
      size_t seen_by_last_keyframe = 0;
      for (size_t m : out.consensus) {
        int64_t newest = -1;
        for (const auto& [kf, index] : matches[m].second->observations) newest = std::max(newest, kf->id);
        out.newest_observer = std::max(out.newest_observer, newest);
        if (last_keyframe_ && newest >= last_keyframe_->id) ++seen_by_last_keyframe;
      }
      out.map_drifted = out.drift && last_keyframe_ && out.newest_observer < last_keyframe_->id;
      out.mostly_old = out.drift && last_keyframe_ && 2 * seen_by_last_keyframe < out.consensus.size();
      spdlog::debug("frame {}: {} object-guided candidates, pose consensus {}, {} agree with the frame's pose",
                    frame.id, pairs.size(), out.consensus.size(), out.agreeing.size());
      return out;
    }
  }
  // Too few to tell a pose: those the frame's pose explains.
  out.agreeing = to_matches(check.Inliers(frame.cam_from_world, pairs));
  return out;
}

void Tracker::GuideByObjectPoints(Frame& frame, const ObjectPointCheck& check) {
  for (size_t m : check.agreeing) {
    const auto& [keypoint, p] = object_matches_[m];
    if (frame.points[size_t(keypoint)]) continue;
    // A point of the previous frame's local map is the local-map search's: it finds it again
    // at its projection, with the scale and viewing-angle gates a match inside a box lacks.
    // Guidance is for the points that search cannot reach.
    if (p->track_reference_for_frame >= frame.id - 1) continue;
    frame.points[size_t(keypoint)] = p;
    frame.outliers[size_t(keypoint)] = false;
    frame.guided[size_t(keypoint)] = true;
  }
}

// The objects' old points agree on a pose the frame's first optimisation did not give.
// - The map is consistent (the last keyframe sees them too): the frame's pose is wrong, as in
//   a blurred frame whose projection search locked onto a pose centimetres off. The frame
//   takes their pose and matches; the second pass searches the local map from there.
// - The map has drifted since the camera was last here (map_drifted). Without mapping to move
//   it back (objects in odometry only), the frame leaves the drifted copy: it takes the old
//   points' pose, and the keyframes made since they were last seen stay out of the local map,
//   so the next frames track the old map alone instead of being torn between the two. The last
//   frame moves with the correction, so the motion model carries on in the old map's world.
void Tracker::SnapToObjectPoints(Frame& frame, const ObjectPointCheck& check) {
  const Rigid3 drifted_from_corrected = frame.cam_from_world.Inverse() * check.cam_from_world;
  if (check.map_drifted) {
    if (last_frame_.has_pose) last_frame_.cam_from_world = last_frame_.cam_from_world * drifted_from_corrected;
    stale_after_id_ = check.newest_observer;
    stale_until_id_ = last_keyframe_->id;
  }
  frame.cam_from_world = check.cam_from_world;
  frame.ResetMatches();
  for (size_t m : check.consensus) {
    const auto& [keypoint, p] = object_matches_[m];
    frame.points[size_t(keypoint)] = p;
    frame.guided[size_t(keypoint)] = true;
  }
  ++guided_stats_.snaps;
  if (check.map_drifted) {
    spdlog::debug("frame {}: snapped onto the old map ({:.1f} mm), keyframes {}..{} left out of the local map",
                  frame.id, 1000 * drifted_from_corrected.translation().norm(), stale_after_id_ + 1, stale_until_id_);
  } else {
    spdlog::debug("frame {}: pose taken from the objects' points ({:.1f} mm away)", frame.id,
                  1000 * drifted_from_corrected.translation().norm());
  }
}

// The objects' old points are few, and a self-consistent wrong set of them (repeated texture, a
// copy of the place that is itself off) proposes a pose as confidently as a right one. The map
// around them has many more points: the frame moves only when significantly more of them match
// it at the proposed pose than at its own, as for mapping's drift corrections. With the map
// drifted, only the old map (the keyframes up to the points' newest observer) votes.
bool Tracker::MapConfirmsSnap(const Frame& frame, const ObjectPointCheck& check) const {
  std::vector<const MapPoint*> points;
  for (size_t m : check.consensus) points.push_back(object_matches_[m].second);
  const int64_t newest = check.map_drifted || !last_keyframe_ ? check.newest_observer : last_keyframe_->id;
  const OldMapVote vote =
      VoteOfTheOldMap(frame.features, frame.cam_from_world, check.cam_from_world, newest,
                      ObserversByCount(points, newest), size_t(config_.mapping.covisible_keyframes),
                      kMapVoteSecondNeighbours, projection_params_);
  spdlog::debug("frame {}: the map ({} points) matches {} at the objects' pose, {} at the frame's", frame.id,
                vote.old_points, vote.at_corrected, vote.at_own);
  return vote.Confirms();
}

void Tracker::CountGuidedMatches(const Frame& frame) {
  // Called after the object points' check (TrackLocalMap): the guided matches it let in passed
  // the first optimisation's chi-square test against the frame's pose (or the snapped one).
  int offered = 0, kept = 0;
  for (size_t i = 0; i < frame.guided.size(); ++i) {
    if (!frame.guided[i]) continue;
    ++offered;
    MapPoint* p = frame.points[i];
    if (!p) continue;
    ++kept;
    // Age: keyframes created since the point's first keyframe.
    guided_stats_.age_keyframes.push_back(double(last_keyframe_->id - p->first_keyframe_id));
  }
  guided_stats_.frames += offered > 0 ? 1 : 0;
  guided_stats_.per_frame.push_back(offered);
  guided_stats_.inliers += kept;
}

bool Tracker::IsInFrustum(MapPoint* point, const Frame& frame, float min_view_cos) const {
  point->track_in_view = false;
  const Eigen::Vector3d pc = frame.cam_from_world * point->position;
  if (pc.z() <= 0) return false;
  const Eigen::Vector2d uv = pinhole_.ProjectUndistorted(pc);
  const float u = float(uv.x()), v = float(uv.y());
  if (!frame.features.bounds.Contains(u, v)) return false;
  const Eigen::Vector3d center = frame.cam_from_world.Inverse().translation();
  const Eigen::Vector3d ray = point->position - center;
  const float distance = float(ray.norm());
  if (distance < point->MinDistanceInvariance() || distance > point->MaxDistanceInvariance()) return false;
  const float view_cos = float(ray.dot(point->normal) / distance);
  if (view_cos < min_view_cos) return false;
  point->track_in_view = true;
  point->track_u = u;
  point->track_v = v;
  point->track_u_right = float(u - config_.bf / pc.z());
  point->track_level = point->PredictScale(distance, frame.features.scales);
  point->track_view_cos = view_cos;
  return true;
}

void Tracker::UpdateLocalMap(Frame& frame) {
  // Local keyframes: those sharing points with the frame, their best covisibles, children
  // and parents (ORB-SLAM2 UpdateLocalKeyFrames).
  std::map<Keyframe*, int, ById> votes;
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (!p) continue;
    if (p->bad) {
      frame.points[i] = nullptr;
      continue;
    }
    for (const auto& [kf, index] : p->observations)
      if (!IsStale(kf)) votes[kf]++;
  }
  if (votes.empty()) return;
  local_keyframes_.clear();
  Keyframe* best = nullptr;
  int best_votes = 0;
  for (const auto& [kf, n] : votes) {
    if (kf->bad) continue;
    if (n > best_votes) {
      best_votes = n;
      best = kf;
    }
    local_keyframes_.push_back(kf);
    kf->track_reference_for_frame = frame.id;
  }
  const size_t direct = local_keyframes_.size();
  for (size_t k = 0; k < direct && local_keyframes_.size() < 80; ++k) {
    Keyframe* kf = local_keyframes_[k];
    for (Keyframe* n : kf->BestCovisibles(10)) {
      if (!n->bad && !IsStale(n) && n->track_reference_for_frame != frame.id) {
        local_keyframes_.push_back(n);
        n->track_reference_for_frame = frame.id;
        break;
      }
    }
    for (Keyframe* child : kf->children) {
      if (!child->bad && !IsStale(child) && child->track_reference_for_frame != frame.id) {
        local_keyframes_.push_back(child);
        child->track_reference_for_frame = frame.id;
        break;
      }
    }
    Keyframe* parent = kf->parent;
    if (parent && !parent->bad && !IsStale(parent) && parent->track_reference_for_frame != frame.id) {
      local_keyframes_.push_back(parent);
      parent->track_reference_for_frame = frame.id;
    }
  }
  // Coarse to fine (VOOM): keyframes that observe the map points of the objects associated in
  // this frame join the local map, most shared points first; they may be long past, so their
  // points are ones the frame-to-frame search cannot reach.
  std::map<Keyframe*, int, ById> object_votes;
  for (MapPoint* p : object_points_) {
    if (!p || p->bad) continue;
    for (const auto& [kf, index] : p->observations)
      if (!kf->bad && !IsStale(kf) && kf->track_reference_for_frame != frame.id) object_votes[kf]++;
  }
  std::vector<std::pair<int, Keyframe*>> ranked;
  for (const auto& [kf, n] : object_votes) ranked.emplace_back(-n, kf);
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  int through_objects = 0;
  for (const auto& [negative_votes, kf] : ranked) {
    if (through_objects >= kMaxObjectLocalKeyframes || local_keyframes_.size() >= 80) break;
    local_keyframes_.push_back(kf);
    kf->track_reference_for_frame = frame.id;
    ++through_objects;
  }
  if (object_guide_) guided_stats_.local_map_keyframes.push_back(through_objects);
  if (best) {
    reference_keyframe_ = best;
    frame.reference_keyframe = best;
  }
  local_points_.clear();
  for (Keyframe* kf : local_keyframes_) {
    for (MapPoint* p : kf->points) {
      if (!p || p->bad || p->track_reference_for_frame == frame.id) continue;
      local_points_.push_back(p);
      p->track_reference_for_frame = frame.id;
    }
  }
}

int Tracker::SearchLocalPoints(Frame& frame) {
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (!p) continue;
    p->visible++;
    p->last_frame_seen = frame.id;
    p->track_in_view = false;
  }
  std::vector<ProjectionCandidate> candidates;
  std::vector<MapPoint*> sources;
  for (MapPoint* p : local_points_) {
    if (p->last_frame_seen == frame.id || p->bad) continue;
    if (!IsInFrustum(p, frame, 0.5f)) continue;
    p->visible++;
    ProjectionCandidate c;
    c.u = p->track_u;
    c.v = p->track_v;
    c.has_right = true;
    c.u_right = p->track_u_right;
    c.level = p->track_level;
    c.min_level = p->track_level - 1;
    c.max_level = p->track_level;
    const float th = (frame.id < last_relocalisation_frame_id_ + 2) ? 5.0f : kLocalMapRadius;
    c.radius_factor = th * RadiusByViewingCos(p->track_view_cos);
    c.descriptor = p->descriptor;
    candidates.push_back(c);
    sources.push_back(p);
  }
  if (candidates.empty()) return 0;
  return AssignProjectionMatches(frame, candidates, sources, ProjectionSearchOptions::LocalMap(config_.tracking));
}

bool Tracker::TrackLocalMap(Frame& frame) {
  bool objects_decided = false;
  if (!object_matches_.empty()) {
    const ObjectPointCheck check = CheckObjectPoints(frame, object_matches_);
    objects_decided = check.decided;
    const bool odometry_only = !object_guide_->FusesInMapping();
    // The recent map has drifted from the old one: a keyframe, so that mapping moves it back
    // (F), or so that the frame's new pose on the old map anchors one (O). With mapping to correct
    // it and Tracking.mapDriftByMajority on, that is so as soon as most of the old points are out
    // of the recent map: a few of them fused into a drifted recent map do not make it the frame's
    // error, and no vote of the map on a snap told right snaps from wrong ones, while mapping's
    // vote on a correction does (README, session 21).
    const bool by_majority = !odometry_only && config_.tracking.map_drift_by_majority;
    const bool map_drift = by_majority ? check.mostly_old : check.map_drifted;
    if (map_drift) {
      frame.object_drift = true;
      ++guided_stats_.drift_frames;
    }
    const bool snap = check.drift && (odometry_only || !map_drift);
    if (snap && (!config_.tracking.confirm_snap_by_map || MapConfirmsSnap(frame, check))) {
      SnapToObjectPoints(frame, check);
    } else if (snap) {
      // The map does not side with the objects' points: the frame keeps its pose, and their
      // keyframes stay out of its local map.
      ++guided_stats_.snaps_refused;
      objects_decided = false;
      if (odometry_only) GuideByObjectPoints(frame, check);
    } else if (odometry_only) {
      GuideByObjectPoints(frame, check);
    }
  }
  // The objects' keyframes join the local map only once their points have told which map the
  // frame is on: joined while the frame straddles a drifted and the old copy, they tear its
  // pose between the two (centimetres on the synthetic revisit).
  if (!objects_decided) object_points_.clear();
  CountGuidedMatches(frame);
  object_matches_.clear();
  UpdateLocalMap(frame);
  SearchLocalPoints(frame);
  OptimizeFramePose(frame);
  RefineRollingShutter(frame, true);
  matches_inliers_ = 0;
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (!p) continue;
    if (!frame.outliers[i]) {
      p->found++;
      if (!p->observations.empty()) ++matches_inliers_;
    }
  }
  const int required = (frame.id < last_relocalisation_frame_id_ + config_.MaxFramesBetweenKeyframes()) ? 50
                                                                                                        : config_.tracking.min_tracked_points;
  return matches_inliers_ >= required;
}

bool Tracker::NeedNewKeyframe(const Frame& frame) const {
  const int max_frames = config_.MaxFramesBetweenKeyframes();
  const size_t num_keyframes = map_.NumKeyframes();
  if (frame.id < last_relocalisation_frame_id_ + max_frames && num_keyframes > size_t(max_frames)) return false;
  // ORB-SLAM2's rule: the reference keyframe's points seen often enough, a depth observation
  // counting twice, so a point two RGB-D keyframes share already counts. Counting keyframes
  // instead (>= 3) starves the count while the map is young: the tracked inliers then stay
  // above 75% of it until tracking is weak (60-100 inliers), keyframes come half as often and
  // one weak frame's pose seeds the next keyframe's points (README, point core on real data).
  const int min_observations = num_keyframes <= 2 ? 2 : 3;
  const int reference_matches = reference_keyframe_ ? reference_keyframe_->TrackedPoints(min_observations) : 0;
  spdlog::debug("frame {}: keyframe decision: {} inliers, reference keyframe {} has {} points seen by >= {} keyframes", frame.id, matches_inliers_, reference_keyframe_ ? reference_keyframe_->id : -1, reference_matches, min_observations);
  const bool idle = sink_ ? sink_->Idle() : true;
  int tracked_close = 0, untracked_close = 0;
  for (size_t i = 0; i < frame.features.size(); ++i) {
    if (!frame.features.IsClose(i)) continue;
    if (frame.points[i] && !frame.outliers[i]) {
      ++tracked_close;
    } else {
      ++untracked_close;
    }
  }
  const bool need_close = tracked_close < 100 && untracked_close > 70;
  const double ratio = num_keyframes < 2 ? 0.4 : 0.75;
  const bool timeout = frame.id >= last_keyframe_frame_id_ + max_frames;
  const bool idle_ok = idle;  // minimum frames between keyframes is 0 for RGB-D
  const bool weak = matches_inliers_ < reference_matches * 0.25 || need_close;
  const bool enough_new = (matches_inliers_ < reference_matches * ratio || need_close) && matches_inliers_ > 15;
  // Keyframes are at most max_frames apart (DESIGN.md), also when the reference keyframe's
  // points are too young to count: a slow camera over a static scene still gets keyframes.
  const bool overdue = timeout && matches_inliers_ > 15;
  // Drift seen through objects: a keyframe now, so that mapping's object-guided fusion can move
  // the recent map onto the old one (at most every other frame while it has not).
  const bool drift = frame.object_drift && matches_inliers_ > 15 && frame.id >= last_keyframe_frame_id_ + 2;
  if (!(((timeout || idle_ok || weak) && enough_new) || overdue || drift)) return false;
  if (idle) return true;
  if (sink_) sink_->InterruptBundleAdjustment();
  return sink_ == nullptr || sink_->QueueSize() < 3;
}

void Tracker::CreateNewKeyframe(Frame& frame) {
  Keyframe* keyframe = map_.AddKeyframe(frame.id, frame.timestamp, frame.features, frame.cam_from_world);
  // The keyframe takes over the frame's matches; local mapping adds the observations.
  for (size_t i = 0; i < frame.points.size(); ++i) {
    MapPoint* p = frame.points[i];
    if (p && !p->bad && !frame.outliers[i]) keyframe->points[i] = p;
  }
  CreatePointsFromDepth(keyframe, frame, false);
  reference_keyframe_ = last_keyframe_ = keyframe;
  frame.reference_keyframe = keyframe;
  last_keyframe_frame_id_ = frame.id;
  created_keyframe_ = keyframe;
}

bool Tracker::Relocalise(Frame& frame) {
  // Candidates: every keyframe, most recent first (no bag-of-words vocabulary). Each is
  // matched by descriptor, a PnP RANSAC pose is refined by pose optimisation and then by
  // a projection search of the candidate's points.
  std::vector<Keyframe*> keyframes = map_.Keyframes();
  std::reverse(keyframes.begin(), keyframes.end());
  if (keyframes.size() > 60) keyframes.resize(60);
  const cv::Mat K = (cv::Mat_<double>(3, 3) << pinhole_.fx, 0, pinhole_.cx, 0, pinhole_.fy, pinhole_.cy, 0, 0, 1);
  for (Keyframe* keyframe : keyframes) {
    const auto matches = MatchMapPointsByDescriptor(frame, keyframe->features, keyframe->points, nullptr, 0.75f);
    std::vector<cv::Point3f> object_points;
    std::vector<cv::Point2f> image_points;
    std::vector<size_t> keypoint_of;
    for (size_t i = 0; i < matches.size(); ++i) {
      if (matches[i] < 0) continue;
      const Eigen::Vector3d& x = keyframe->points[size_t(matches[i])]->position;
      object_points.emplace_back(float(x.x()), float(x.y()), float(x.z()));
      image_points.push_back(frame.features.keypoints_undistorted[i].pt);
      keypoint_of.push_back(i);
    }
    if (object_points.size() < 15) continue;
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    bool solved = false;
    try {
      solved = cv::solvePnPRansac(object_points, image_points, K, cv::noArray(), rvec, tvec, false, 300, 4.0f, 0.99,
                                  inliers, cv::SOLVEPNP_EPNP);
    } catch (const cv::Exception&) {
      solved = false;
    }
    if (!solved || inliers.size() < 10) continue;
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix3d rotation;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) rotation(r, c) = R.at<double>(r, c);
    frame.cam_from_world = Rigid3(rotation, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
    frame.has_pose = true;
    frame.ResetMatches();
    for (int k : inliers) frame.points[keypoint_of[size_t(k)]] = keyframe->points[size_t(matches[keypoint_of[size_t(k)]])];
    OptimizeFramePose(frame);
    int good = DiscardOutliers(frame);
    if (good < 10) continue;
    // Widen with the candidate's points by projection.
    std::vector<ProjectionCandidate> candidates;
    std::vector<MapPoint*> sources;
    std::set<MapPoint*> matched(frame.points.begin(), frame.points.end());
    for (MapPoint* p : keyframe->MapPoints()) {
      if (matched.count(p)) continue;
      const Eigen::Vector3d pc = frame.cam_from_world * p->position;
      if (pc.z() <= 0) continue;
      ProjectionCandidate c;
      const Eigen::Vector2d uv = pinhole_.ProjectUndistorted(pc);
      c.u = float(uv.x());
      c.v = float(uv.y());
      if (!frame.features.bounds.Contains(c.u, c.v)) continue;
      c.level = p->PredictScale(float((p->position - frame.cam_from_world.Inverse().translation()).norm()),
                                frame.features.scales);
      c.radius_factor = 10.0f;
      c.descriptor = p->descriptor;
      candidates.push_back(c);
      sources.push_back(p);
    }
    ProjectionSearchOptions search;
    search.max_distance = config_.tracking.match_threshold_high;
    search.ratio = 0.9f;
    AssignProjectionMatches(frame, candidates, sources, search);
    OptimizeFramePose(frame);
    good = DiscardOutliers(frame);
    if (good >= 50) {
      reference_keyframe_ = keyframe;
      spdlog::info("relocalised against keyframe {} with {} inliers", keyframe->id, good);
      return true;
    }
  }
  frame.has_pose = false;
  frame.ResetMatches();
  return false;
}

std::vector<FrameData> Tracker::TrackedFrames() const {
  std::vector<FrameData> out;
  out.reserve(records_.size());
  for (const auto& r : records_) {
    Keyframe* kf = r.reference;
    Rigid3 cam_from_kf = r.cam_from_reference;
    // A culled reference is replaced by its parent through the stored relative pose.
    for (int guard = 0; kf && kf->bad && guard < 1000; ++guard) {
      cam_from_kf = cam_from_kf * kf->cam_from_parent;
      kf = kf->parent;
    }
    if (!kf) continue;
    const Rigid3 cam_from_world = cam_from_kf * kf->cam_from_world;
    out.push_back({r.timestamp, cam_from_world.Inverse(), r.rgb_path, r.depth_path});
  }
  return out;
}

}  // namespace voom
