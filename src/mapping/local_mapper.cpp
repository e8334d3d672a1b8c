#include "voom/mapping/local_mapper.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include <Eigen/SVD>

#include <spdlog/spdlog.h>

#include "voom/features/orb_matcher.h"
#include "voom/mapping/local_ba.h"
#include "voom/mapping/projection_fusion.h"

namespace voom {

namespace {
constexpr size_t kFusionSecondNeighbours = 5;
}  // namespace

// A local BA problem copied from the map, and the map objects its entries stand for.
struct LocalMapper::BundleAdjustmentJob {
  Keyframe* keyframe = nullptr;
  std::vector<Keyframe*> local, fixed;
  std::vector<MapPoint*> points;
  std::vector<BaKeyframe> ba_keyframes;
  std::vector<BaPoint> ba_points;
  std::vector<BaObservation> ba_observations;
  std::vector<std::pair<Keyframe*, MapPoint*>> observation_of;
  LocalBaResult result;
  double ms = 0;  // collect + solve
};

LocalMapper::LocalMapper(const SystemConfig& config, Map& map, StageTimer& timer, MapperSchedule schedule)
    : config_(config), pinhole_(config.camera.Undistorted()),
      intrinsics_(ProjectionIntrinsics::From(config.camera, config.bf, config.tracking.disparity_sigma)), map_(map), timer_(timer),
      schedule_(schedule), sequential_(schedule == MapperSchedule::kInline) {
  fusion_params_ = ProjectionFusionParams::FromTracking(pinhole_, intrinsics_, config_.tracking);
  if (!sequential_) thread_ = std::thread([this] { Loop(); });
}

LocalMapper::~LocalMapper() { StopThread(); }

void LocalMapper::InsertKeyframe(Keyframe* keyframe) {
  if (sequential_) {
    ApplyPendingInline();
    const auto start = std::chrono::steady_clock::now();
    PrepareKeyframe(keyframe);
    if (pending_job_) SolveBundleAdjustment(*pending_job_);
    pending_ms_ = MillisecondsSince(start);
    pending_frames_left_ = config_.mapping.bundle_adjustment_lag;
    return;
  }
  {
    std::unique_lock<std::mutex> lock(queue_mutex_);
    RethrowThreadError();
    if (schedule_ == MapperSchedule::kLockstep) {
      // The previous keyframe's BA result is applied before this keyframe is mapped.
      apply_through_ = inserted_;
      queue_cv_.notify_all();
      idle_cv_.wait(lock, [this] { return (queue_.empty() && !busy_) || thread_error_; });
      RethrowThreadError();
      pending_frames_left_ = config_.mapping.bundle_adjustment_lag;
    }
    queue_.push_back(keyframe);
    ++inserted_;
    abort_ba_ = schedule_ == MapperSchedule::kFree;
  }
  queue_cv_.notify_all();
}

void LocalMapper::BeforeFrame() {
  if (sequential_) {
    if (pending_keyframe_ && --pending_frames_left_ <= 0) ApplyPendingInline();
    return;
  }
  if (schedule_ != MapperSchedule::kLockstep) return;
  std::unique_lock<std::mutex> lock(queue_mutex_);
  idle_cv_.wait(lock, [this] { return (queue_.empty() && (!busy_ || prepared_)) || thread_error_; });
  RethrowThreadError();
  if (busy_ && --pending_frames_left_ <= 0) {
    apply_through_ = inserted_;
    queue_cv_.notify_all();
    idle_cv_.wait(lock, [this] { return !busy_ || thread_error_; });
    RethrowThreadError();
  }
}

void LocalMapper::WaitUntilMapSettled() {
  if (sequential_) return;
  if (schedule_ == MapperSchedule::kFree) {
    WaitUntilIdle();
    return;
  }
  std::unique_lock<std::mutex> lock(queue_mutex_);
  idle_cv_.wait(lock, [this] { return (queue_.empty() && (!busy_ || prepared_)) || thread_error_; });
  RethrowThreadError();
}

bool LocalMapper::Idle() const {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  // Lockstep: a keyframe between steps (1) and (3) does not make mapping busy for the tracker
  // (its BA is joined at a fixed point), so the tracker's decisions do not depend on timing.
  if (schedule_ == MapperSchedule::kLockstep) return queue_.empty() && (!busy_ || prepared_);
  return queue_.empty() && !busy_;
}

void LocalMapper::WaitUntilIdle() {
  if (sequential_) {
    ApplyPendingInline();
    return;
  }
  std::unique_lock<std::mutex> lock(queue_mutex_);
  apply_through_ = inserted_;
  queue_cv_.notify_all();
  idle_cv_.wait(lock, [this] { return (queue_.empty() && !busy_) || thread_error_; });
  RethrowThreadError();
}

bool LocalMapper::Failed() const {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  return thread_error_ != nullptr;
}

void LocalMapper::RethrowThreadError() const {
  if (thread_error_) std::rethrow_exception(thread_error_);
}

size_t LocalMapper::QueueSize() const {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  return queue_.size();
}

bool LocalMapper::HasQueued() const {
  if (sequential_) return false;
  std::lock_guard<std::mutex> lock(queue_mutex_);
  return !queue_.empty();
}

void LocalMapper::Finish() {
  if (sequential_) {
    ApplyPendingInline();
    return;
  }
  StopThread();
  std::lock_guard<std::mutex> lock(queue_mutex_);
  RethrowThreadError();
}

void LocalMapper::StopThread() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    finish_requested_ = true;
    apply_through_ = inserted_;
  }
  queue_cv_.notify_all();
  thread_.join();
}

void LocalMapper::Loop() {
  for (;;) {
    Keyframe* keyframe = nullptr;
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      queue_cv_.wait(lock, [this] { return !queue_.empty() || finish_requested_; });
      if (queue_.empty()) return;  // finish requested and drained
      keyframe = queue_.front();
      queue_.pop_front();
      busy_ = true;
      prepared_ = false;
      ++popped_;
      abort_ba_ = false;
    }
    std::exception_ptr error;
    try {
      const auto start = std::chrono::steady_clock::now();
      PrepareKeyframe(keyframe);
      if (schedule_ == MapperSchedule::kLockstep) {
        {
          std::lock_guard<std::mutex> lock(queue_mutex_);
          prepared_ = true;
        }
        idle_cv_.notify_all();
      }
      if (pending_job_) SolveBundleAdjustment(*pending_job_);
      pending_ms_ = MillisecondsSince(start);
      if (schedule_ == MapperSchedule::kLockstep) {
        std::unique_lock<std::mutex> lock(queue_mutex_);
        queue_cv_.wait(lock, [this] { return apply_through_ >= popped_; });
      }
      FinishKeyframe(keyframe);
    } catch (...) {
      error = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      busy_ = false;
      prepared_ = false;
      if (error) {
        // The thread's exception boundary: the error is kept for the tracking thread, which
        // rethrows it at its next call (insert, wait, finish); nothing more is mapped.
        thread_error_ = error;
        queue_.clear();
      }
    }
    idle_cv_.notify_all();
    if (error) return;
  }
}

void LocalMapper::PrepareKeyframe(Keyframe* keyframe) {
  pending_keyframe_ = keyframe;
  pending_job_.reset();
  std::lock_guard<std::mutex> lock(map_.mutex());
  InsertIntoMap(keyframe);
  CullRecentPoints(keyframe);
  CreateNewPoints(keyframe);
  if (!HasQueued()) {
    FuseWithNeighbours(keyframe);
    FuseObjectPoints(keyframe);
    pending_job_ = CollectBundleAdjustment(keyframe);
  }
}

void LocalMapper::FinishKeyframe(Keyframe* keyframe) {
  const auto start = std::chrono::steady_clock::now();
  if (pending_job_) ApplyBundleAdjustment(*pending_job_);
  pending_job_.reset();
  pending_keyframe_ = nullptr;
  // Objects take the keyframe even when BA was skipped for a queued keyframe.
  if (after_bundle_adjustment) after_bundle_adjustment(keyframe);
  if (!HasQueued()) {
    std::lock_guard<std::mutex> lock(map_.mutex());
    CullKeyframes(keyframe);
  }
  timer_.Add("local_mapping", pending_ms_ + MillisecondsSince(start));
}

void LocalMapper::ApplyPendingInline() {
  if (pending_keyframe_) FinishKeyframe(pending_keyframe_);
}

void LocalMapper::InsertIntoMap(Keyframe* keyframe) {
  if (keyframe->bad) return;
  for (size_t i = 0; i < keyframe->points.size(); ++i) {
    MapPoint* p = keyframe->points[i];
    if (!p) continue;
    if (p->bad) {
      keyframe->points[i] = nullptr;
      continue;
    }
    if (p->IndexIn(keyframe) < 0) {
      p->AddObservation(keyframe, int(i));
      p->UpdateNormalAndDepth();
      p->ComputeDistinctiveDescriptor();
    } else if (p->first_keyframe_id == keyframe->id) {
      // Created from this keyframe's depth by the tracker: watch it for culling.
      recent_points_.push_back(p);
    }
  }
  keyframe->UpdateConnections();
}

void LocalMapper::CullRecentPoints(Keyframe* keyframe) {
  const int min_observations = 3;  // stereo / RGB-D
  for (auto it = recent_points_.begin(); it != recent_points_.end();) {
    MapPoint* p = *it;
    const int64_t age = keyframe->id - p->first_keyframe_id;
    if (p->bad) {
      it = recent_points_.erase(it);
    } else if (p->FoundRatio() < 0.25f) {
      map_.ErasePoint(p);
      it = recent_points_.erase(it);
    } else if (age >= 2 && p->NumObservations() <= min_observations) {
      map_.ErasePoint(p);
      it = recent_points_.erase(it);
    } else if (age >= 3) {
      it = recent_points_.erase(it);
    } else {
      ++it;
    }
  }
}

void LocalMapper::CreateNewPoints(Keyframe* keyframe) {
  const FrameFeatures& f1 = keyframe->features;
  const Rigid3 cam1_from_world = keyframe->cam_from_world;
  const Rigid3 world_from_cam1 = cam1_from_world.Inverse();
  const Eigen::Vector3d center1 = world_from_cam1.translation();
  const double baseline_min = config_.bf / config_.camera.fx;
  const float scale_check = 1.5f * f1.scales.scale_factor;
  std::vector<bool> available1(f1.size());
  for (size_t i = 0; i < f1.size(); ++i) available1[i] = keyframe->points[i] == nullptr;
  TriangulationSearchOptions search;
  search.max_distance = config_.tracking.match_threshold_low;

  for (Keyframe* other : keyframe->BestCovisibles(size_t(config_.mapping.covisible_keyframes))) {
    if (HasQueued()) return;
    const Rigid3 cam2_from_world = other->cam_from_world;
    const Eigen::Vector3d center2 = other->CameraCenter();
    if ((center2 - center1).norm() < baseline_min) continue;
    const FrameFeatures& f2 = other->features;
    std::vector<bool> available2(f2.size());
    for (size_t i = 0; i < f2.size(); ++i) available2[i] = other->points[i] == nullptr;
    const Rigid3 cam2_from_cam1 = cam2_from_world * world_from_cam1;
    const auto pairs = SearchForTriangulation(f1, f2, cam2_from_cam1, pinhole_, search, &available1, &available2);
    const Rigid3 world_from_cam2 = cam2_from_world.Inverse();
    for (const auto& [i1, i2] : pairs) {
      if (!available1[size_t(i1)]) continue;
      const cv::KeyPoint& k1 = f1.keypoints_undistorted[size_t(i1)];
      const cv::KeyPoint& k2 = f2.keypoints_undistorted[size_t(i2)];
      const bool stereo1 = f1.HasDepth(size_t(i1));
      const bool stereo2 = f2.HasDepth(size_t(i2));
      const Eigen::Vector3d ray1 =
          world_from_cam1.rotation() * Eigen::Vector3d((k1.pt.x - pinhole_.cx) / pinhole_.fx, (k1.pt.y - pinhole_.cy) / pinhole_.fy, 1.0);
      const Eigen::Vector3d ray2 =
          world_from_cam2.rotation() * Eigen::Vector3d((k2.pt.x - pinhole_.cx) / pinhole_.fx, (k2.pt.y - pinhole_.cy) / pinhole_.fy, 1.0);
      const double cos_rays = ray1.dot(ray2) / (ray1.norm() * ray2.norm());
      const double cos_stereo1 = stereo1 ? std::cos(2 * std::atan2(baseline_min / 2, f1.depth[size_t(i1)])) : 2.0;
      const double cos_stereo2 = stereo2 ? std::cos(2 * std::atan2(baseline_min / 2, f2.depth[size_t(i2)])) : 2.0;
      const double cos_stereo = std::min(cos_stereo1, cos_stereo2);
      Eigen::Vector3d x_world;
      if (cos_rays < cos_stereo && cos_rays > 0 && (stereo1 || stereo2 || cos_rays < 0.9998)) {
        // Linear triangulation (DLT) from the two projection matrices.
        Eigen::Matrix4d A;
        const Matrix34d P1 = cam1_from_world.Matrix34();
        const Matrix34d P2 = cam2_from_world.Matrix34();
        const double x1 = (k1.pt.x - pinhole_.cx) / pinhole_.fx, y1 = (k1.pt.y - pinhole_.cy) / pinhole_.fy;
        const double x2 = (k2.pt.x - pinhole_.cx) / pinhole_.fx, y2 = (k2.pt.y - pinhole_.cy) / pinhole_.fy;
        A.row(0) = x1 * P1.row(2) - P1.row(0);
        A.row(1) = y1 * P1.row(2) - P1.row(1);
        A.row(2) = x2 * P2.row(2) - P2.row(0);
        A.row(3) = y2 * P2.row(2) - P2.row(1);
        Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
        const Eigen::Vector4d h = svd.matrixV().col(3);
        if (std::abs(h(3)) < 1e-12) continue;
        x_world = h.head<3>() / h(3);
      } else if (stereo1 && cos_stereo1 < cos_stereo2) {
        x_world = world_from_cam1 * f1.UnprojectKeypoint(size_t(i1), pinhole_);
      } else if (stereo2 && cos_stereo2 < cos_stereo1) {
        x_world = world_from_cam2 * f2.UnprojectKeypoint(size_t(i2), pinhole_);
      } else {
        continue;
      }
      // Positive depth, reprojection error and scale consistency in both views.
      auto consistent = [&](const Rigid3& cam_from_world, const FrameFeatures& f, int index) {
        const Eigen::Vector3d pc = cam_from_world * x_world;
        if (pc.z() <= 0) return false;
        const Eigen::Vector2d uv = pinhole_.ProjectUndistorted(pc);
        return WithinFusionChi2(f, size_t(index), uv.x(), uv.y(), uv.x() - config_.bf / pc.z(), fusion_params_);
      };
      if (!consistent(cam1_from_world, f1, i1) || !consistent(cam2_from_world, f2, i2)) continue;
      const double d1 = (x_world - center1).norm(), d2 = (x_world - center2).norm();
      if (d1 == 0 || d2 == 0) continue;
      const float ratio_distance = float(d2 / d1);
      const float ratio_octave = f1.scales.scale_factors[size_t(k1.octave)] / f2.scales.scale_factors[size_t(k2.octave)];
      if (ratio_distance * scale_check < ratio_octave || ratio_distance > ratio_octave * scale_check) continue;

      MapPoint* point = map_.AddPoint(x_world, keyframe, keyframe->frame_id);
      point->AddObservation(keyframe, i1);
      point->AddObservation(other, i2);
      keyframe->AddPoint(point, i1);
      other->AddPoint(point, i2);
      // Colour from the keyframe's stored colour of the nearest point would need the
      // image; the tracker colours depth points, triangulated ones take a neighbour's.
      for (MapPoint* q : keyframe->points) {
        if (q && q != point && q->first_keyframe_id == keyframe->id) {
          point->color = q->color;
          break;
        }
      }
      point->ComputeDistinctiveDescriptor();
      point->UpdateNormalAndDepth();
      available1[size_t(i1)] = false;
      recent_points_.push_back(point);
    }
  }
}

void LocalMapper::FuseWithNeighbours(Keyframe* keyframe) {
  std::vector<Keyframe*> targets;
  for (Keyframe* n : keyframe->BestCovisibles(size_t(config_.mapping.covisible_keyframes))) {
    if (n->bad || n->fuse_target_for_keyframe == keyframe->id) continue;
    targets.push_back(n);
    n->fuse_target_for_keyframe = keyframe->id;
  }
  const size_t first = targets.size();
  for (size_t k = 0; k < first; ++k) {
    for (Keyframe* n2 : targets[k]->BestCovisibles(kFusionSecondNeighbours)) {
      if (n2->bad || n2->fuse_target_for_keyframe == keyframe->id || n2 == keyframe) continue;
      targets.push_back(n2);
      n2->fuse_target_for_keyframe = keyframe->id;
    }
  }
  // Current points into the neighbours, then the neighbours' points into the current.
  const std::vector<MapPoint*> own = keyframe->MapPoints();
  for (Keyframe* target : targets) FuseByProjection(map_, target, own, fusion_params_);
  std::vector<MapPoint*> candidates;
  for (Keyframe* target : targets) {
    for (MapPoint* p : target->MapPoints()) {
      if (p->fuse_candidate_for_keyframe == keyframe->id) continue;
      p->fuse_candidate_for_keyframe = keyframe->id;
      candidates.push_back(p);
    }
  }
  FuseByProjection(map_, keyframe, candidates, fusion_params_);
  for (MapPoint* p : keyframe->MapPoints()) {
    p->ComputeDistinctiveDescriptor();
    p->UpdateNormalAndDepth();
  }
  keyframe->UpdateConnections();
}

// The objects' points are few, and a self-consistent wrong set of them (a copy of the place
// that is itself off, repeated texture) proposes a wrong correction as confidently as a right
// one. The old map around the place has many more points: the correction goes ahead only when
// significantly more of them match the keyframe at the corrected pose than at its own.
ConfirmCorrection LocalMapper::OldMapConfirmsCorrection() const {
  return [this](const Keyframe& keyframe, const Rigid3& corrected, int64_t newest_old,
                const std::vector<Keyframe*>& observers) {
    const OldMapVote vote = VoteOfTheOldMap(keyframe.features, keyframe.cam_from_world, corrected, newest_old, observers,
                                            size_t(config_.mapping.covisible_keyframes), kFusionSecondNeighbours,
                                            fusion_params_);
    spdlog::debug("keyframe {}: the old map ({} points) matches {} at the corrected pose, {} at its own", keyframe.id,
                  vote.old_points, vote.at_corrected, vote.at_own);
    return vote.Confirms();
  };
}

void LocalMapper::FuseObjectPoints(Keyframe* keyframe) {
  if (!object_point_sets || keyframe->bad) return;
  const auto sets = object_point_sets(keyframe);
  if (sets.empty()) return;
  const PoseConsensus check(intrinsics_, PoseOptimizerOptions::FromTracking(config_.tracking));
  ObjectFusionOptions options;
  if (config_.mapping.confirm_correction_by_old_map) options.confirm_correction = OldMapConfirmsCorrection();
  const ObjectFusionResult result = voom::FuseObjectPoints(map_, keyframe, sets, pinhole_, check, options);
  if (result.correction_refused) ++object_fusion_stats_.corrections_refused;
  if (!result.accepted || result.added + result.merged + result.corrected_keyframes == 0) return;
  ++object_fusion_stats_.keyframes;
  object_fusion_stats_.points += size_t(result.added + result.merged);
  spdlog::debug("keyframe {}: object fusion: {} matches, {} verified, {} observations added, {} duplicates merged",
                keyframe->id, result.matches, result.inliers, result.added, result.merged);
  if (result.corrected_keyframes > 0) {
    object_fusion_stats_.corrections_mm.push_back(1000 * result.correction_shift);
    if (config_.mapping.fuse_corrected_window) {
      const int merged = FuseCorrectedWindow(map_, keyframe, result.newest_old_keyframe,
                                             size_t(config_.mapping.covisible_keyframes), kFusionSecondNeighbours,
                                             fusion_params_);
      object_fusion_stats_.window_fused += size_t(merged);
      spdlog::debug("keyframe {}: corrected window fused with the old map: {} points", keyframe->id, merged);
    }
    spdlog::debug("keyframe {}: drift {:.1f} mm, {:.2f} deg corrected on the {} keyframes after keyframe {} ({} points)",
                  keyframe->id, 1000 * result.correction_shift, result.correction_angle * 180 / M_PI,
                  result.corrected_keyframes, result.newest_old_keyframe, result.corrected_points);
  }
}

std::unique_ptr<LocalMapper::BundleAdjustmentJob> LocalMapper::CollectBundleAdjustment(Keyframe* keyframe) {
  // The map is locked by the caller.
  const auto start = std::chrono::steady_clock::now();
  if (keyframe->bad || map_.NumKeyframes() < 3) return nullptr;
  abort_ba_ = false;
  auto job = std::make_unique<BundleAdjustmentJob>();
  job->keyframe = keyframe;
  std::vector<Keyframe*>& local = job->local;
  std::vector<Keyframe*>& fixed = job->fixed;
  std::vector<MapPoint*>& points = job->points;
  local.push_back(keyframe);
  keyframe->ba_local_for_keyframe = keyframe->id;
  for (Keyframe* n : keyframe->ordered_connections) {
    if (n->bad || n->ba_local_for_keyframe == keyframe->id) continue;
    n->ba_local_for_keyframe = keyframe->id;
    local.push_back(n);
  }
  size_t through_objects = 0;
  if (extra_ba_keyframes) {
    for (Keyframe* n : extra_ba_keyframes(keyframe)) {
      if (!n || n->bad || n->ba_local_for_keyframe == keyframe->id) continue;
      n->ba_local_for_keyframe = keyframe->id;
      local.push_back(n);
      ++through_objects;
    }
  }
  ba_object_keyframes_.push_back(double(through_objects));
  for (Keyframe* kf : local) {
    for (MapPoint* p : kf->MapPoints()) {
      if (p->ba_local_for_keyframe == keyframe->id) continue;
      p->ba_local_for_keyframe = keyframe->id;
      points.push_back(p);
    }
  }
  for (MapPoint* p : points) {
    for (const auto& [kf, index] : p->observations) {
      if (kf->bad || kf->ba_local_for_keyframe == keyframe->id || kf->ba_fixed_for_keyframe == keyframe->id) continue;
      kf->ba_fixed_for_keyframe = keyframe->id;
      fixed.push_back(kf);
    }
  }
  std::map<const Keyframe*, int> keyframe_index;
  for (Keyframe* kf : local) {
    keyframe_index[kf] = int(job->ba_keyframes.size());
    // The first keyframe anchors the map.
    job->ba_keyframes.push_back({kf->id, kf->cam_from_world, kf->id == 0});
  }
  for (Keyframe* kf : fixed) {
    keyframe_index[kf] = int(job->ba_keyframes.size());
    job->ba_keyframes.push_back({kf->id, kf->cam_from_world, true});
  }
  for (size_t pi = 0; pi < points.size(); ++pi) {
    MapPoint* p = points[pi];
    job->ba_points.push_back({p->id, p->position});
    for (const auto& [kf, index] : p->observations) {
      auto it = keyframe_index.find(kf);
      if (it == keyframe_index.end()) continue;
      const FrameFeatures& f = kf->features;
      const cv::KeyPoint& kp = f.keypoints_undistorted[size_t(index)];
      BaObservation o;
      o.keyframe_index = it->second;
      o.point_index = int(pi);
      o.pixel = {kp.pt.x, kp.pt.y};
      o.u_right = f.HasDepth(size_t(index)) && f.u_right[size_t(index)] >= 0 ? f.u_right[size_t(index)] : -1.0;
      o.inv_sigma2 = f.scales.inv_level_sigma2[size_t(kp.octave)];
      job->ba_observations.push_back(o);
      job->observation_of.emplace_back(kf, p);
    }
  }
  job->ms = MillisecondsSince(start);
  return job;
}

void LocalMapper::SolveBundleAdjustment(BundleAdjustmentJob& job) {
  const auto start = std::chrono::steady_clock::now();
  LocalBaOptions options = LocalBaOptions::FromConfig(config_.mapping, config_.tracking);
  // Only the free schedule lets a new keyframe cut a BA short (which then depends on timing).
  if (schedule_ == MapperSchedule::kFree) options.stop_requested = &abort_ba_;
  job.result = RunLocalBundleAdjustment(job.ba_keyframes, job.ba_points, job.ba_observations, intrinsics_, options);
  job.ms += MillisecondsSince(start);
}

void LocalMapper::ApplyBundleAdjustment(BundleAdjustmentJob& job) {
  const auto start = std::chrono::steady_clock::now();
  const LocalBaResult& result = job.result;
  if (!result.ran) return;
  Keyframe* keyframe = job.keyframe;
  std::lock_guard<std::mutex> lock(map_.mutex());
  for (int o : result.outlier_observations) {
    auto [kf, p] = job.observation_of[size_t(o)];
    if (p->bad || kf->bad) continue;
    kf->ErasePoint(p);
    if (p->EraseObservation(kf)) map_.ErasePoint(p);
  }
  for (size_t k = 0; k < job.local.size(); ++k) {
    Keyframe* kf = job.local[k];
    if (!kf->bad && !job.ba_keyframes[k].fixed) {
      if (spdlog::should_log(spdlog::level::debug)) {
        const Eigen::Vector3d c = job.ba_keyframes[k].cam_from_world.Inverse().translation();
        spdlog::debug("BA of keyframe {}: keyframe {} (frame {}) moved {:.1f} mm to {:.4f} {:.4f} {:.4f}",
                      keyframe->id, kf->id, kf->frame_id, 1e3 * (c - kf->CameraCenter()).norm(), c.x(), c.y(), c.z());
      }
      kf->cam_from_world = job.ba_keyframes[k].cam_from_world;
    }
  }
  spdlog::debug("BA of keyframe {}: {} local, {} fixed keyframes, {} points, {} observations, {} outliers, "
                "rmse {:.3f} -> {:.3f} px, {} iterations, {:.1f} ms CPU",
                keyframe->id, job.local.size(), job.fixed.size(), job.points.size(), job.ba_observations.size(),
                result.outlier_observations.size(), result.initial_rmse_px, result.final_rmse_px, result.num_iterations,
                result.cpu_ms);
  for (size_t pi = 0; pi < job.points.size(); ++pi) {
    MapPoint* p = job.points[pi];
    if (p->bad) continue;
    p->position = job.ba_points[pi].point_world;
    p->UpdateNormalAndDepth();
  }
  ++num_ba_;
  timer_.Add("local_ba", job.ms + MillisecondsSince(start));
}

void LocalMapper::CullKeyframes(Keyframe* keyframe) {
  // A keyframe is redundant when 90% of its close points are seen by at least three
  // other keyframes at the same or a finer scale.
  const double redundancy = config_.mapping.keyframe_redundancy;
  for (Keyframe* kf : keyframe->BestCovisibles(keyframe->ordered_connections.size())) {
    if (kf->id == 0 || kf->bad || kf == keyframe) continue;
    int considered = 0, redundant = 0;
    const FrameFeatures& f = kf->features;
    for (size_t i = 0; i < kf->points.size(); ++i) {
      MapPoint* p = kf->points[i];
      if (!p || p->bad) continue;
      if (!f.IsClose(i)) continue;
      ++considered;
      if (p->observations.size() <= 3) continue;
      const int level = f.keypoints_undistorted[i].octave;
      int seen = 0;
      for (const auto& [other, index] : p->observations) {
        if (other == kf || other->bad) continue;
        if (other->features.keypoints_undistorted[size_t(index)].octave <= level + 1 && ++seen >= 3) break;
      }
      if (seen >= 3) ++redundant;
    }
    if (considered > 0 && redundant > redundancy * considered) {
      map_.EraseKeyframe(kf);
      if (on_keyframe_culled) on_keyframe_culled(kf);
    }
  }
}

}  // namespace voom
