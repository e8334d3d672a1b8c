#pragma once
// ORB-SLAM2-style local mapping (no loop closure): keyframe insertion, recent map point
// culling, new points by triangulation with covisible keyframes, fusion of duplicates,
// local bundle adjustment and redundant-keyframe culling. Runs inline, or in its own thread
// either in lockstep with tracking (deterministic, equal to inline) or free (as with a live
// camera). Objects plug in through `extra_ba_keyframes`: keyframes retrieved through the object
// graph join local BA.
//
// In the deterministic schedules a keyframe is mapped in three steps: (1) insertion, point
// culling, new points, fusion and the copy of the local BA problem, before tracking goes on;
// (2) the BA solve on that copy, while tracking goes on (the thread) or at once (inline);
// (3) the BA result written back, the objects' update and keyframe culling, at a fixed point:
// before tracking the frame Mapping.bundleAdjustmentLag frames later, or before the next
// keyframe. The tracker never sees the map between (1) and (3) change, so the results do not
// depend on timing.
#include <atomic>
#include <cstdint>
#include <condition_variable>
#include <deque>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <exception>
#include <thread>
#include <vector>

#include "voom/core/config.h"
#include "voom/core/timing.h"
#include "voom/map/map.h"
#include "voom/mapping/object_point_fusion.h"
#include "voom/mapping/projection_fusion.h"
#include "voom/tracking/keyframe_sink.h"
#include "voom/tracking/pose_optimizer.h"

namespace voom {

enum class MapperSchedule {
  kInline,    // in the caller's thread, inside InsertKeyframe / BeforeFrame
  kLockstep,  // own thread, joined deterministically (results equal kInline)
  kFree,      // own thread, never waited for; BA interrupted by new keyframes (ORB-SLAM2)
};

class LocalMapper : public KeyframeSink {
 public:
  LocalMapper(const SystemConfig& config, Map& map, StageTimer& timer, MapperSchedule schedule);
  ~LocalMapper() override;

  void InsertKeyframe(Keyframe* keyframe) override;
  bool Idle() const override;
  size_t QueueSize() const override;
  void InterruptBundleAdjustment() override { abort_ba_ = true; }
  void WaitUntilIdle() override;
  // Blocks until the map is what the tracker's next frame will see, without bringing a pending
  // BA result forward (lockstep: step (1) of the last keyframe done; free: everything queued
  // mapped; inline: nothing to wait for). For readers of the map between frames.
  void WaitUntilMapSettled();
  // Deterministic schedules: called before tracking each frame. Waits until step (1) of the last
  // keyframe is done and applies a BA result that is due (see above).
  void BeforeFrame();

  // Processes everything queued and stops the thread. An exception thrown while mapping in the
  // thread is rethrown here, by WaitUntilIdle() and by the next InsertKeyframe().
  void Finish();
  // True once the mapping thread has stopped on an error (the one the calls above rethrow),
  // so a caller can tell that error from its own thread's.
  bool Failed() const;

  // Hook (objects): extra keyframes for the local BA of `keyframe`, called with the map
  // locked. They are optimised with the local window.
  std::function<std::vector<Keyframe*>(Keyframe* keyframe)> extra_ba_keyframes;
  // Hook (objects): per associated detection of `keyframe`, its keypoints and the object's
  // map points, for object-guided fusion before local BA (map locked).
  std::function<std::vector<ObjectPointCandidates>(Keyframe* keyframe)> object_point_sets;
  // Hook (objects): called for every keyframe after local BA (or where it would run), with
  // the map unlocked.
  std::function<void(Keyframe* keyframe)> after_bundle_adjustment;
  // Hook (objects): called for a keyframe just culled, with the map locked.
  std::function<void(Keyframe* keyframe)> on_keyframe_culled;

  size_t num_bundle_adjustments() const { return num_ba_; }
  // Per local BA window collected: the keyframes that joined it through objects
  // (`extra_ba_keyframes`, not already in it as point-covisible ones).
  const std::vector<double>& ba_object_keyframes() const { return ba_object_keyframes_; }
  // Object-guided fusion over the run (object_point_fusion.h).
  struct ObjectFusionStats {
    size_t keyframes = 0;                // keyframes that took old points or a correction
    size_t points = 0;                   // old points linked to them (observations added + duplicates merged)
    std::vector<double> corrections_mm;  // drift corrections, at the keyframe's camera centre
    size_t window_fused = 0;             // corrected keyframes' points fused with the old map
    size_t corrections_refused = 0;      // drift corrections the old map did not confirm
  };
  const ObjectFusionStats& object_fusion_stats() const { return object_fusion_stats_; }

 private:
  void Loop();
  void StopThread();
  void RethrowThreadError() const;  // with queue_mutex_ held
  void InsertIntoMap(Keyframe* keyframe);
  void CullRecentPoints(Keyframe* keyframe);
  void CreateNewPoints(Keyframe* keyframe);
  void FuseWithNeighbours(Keyframe* keyframe);
  void FuseObjectPoints(Keyframe* keyframe);
  // ObjectFusionOptions::confirm_correction: the old map around the place must match the
  // keyframe significantly better at the corrected pose than at its own (OldMapVote). Map locked.
  ConfirmCorrection OldMapConfirmsCorrection() const;
  // Local BA in three steps: the problem copied from the map (map locked), solved (map
  // unlocked), written back (map locked).
  struct BundleAdjustmentJob;
  std::unique_ptr<BundleAdjustmentJob> CollectBundleAdjustment(Keyframe* keyframe);
  void SolveBundleAdjustment(BundleAdjustmentJob& job);
  void ApplyBundleAdjustment(BundleAdjustmentJob& job);
  // Step (1), step (2) and step (3) of mapping a keyframe.
  void PrepareKeyframe(Keyframe* keyframe);
  void FinishKeyframe(Keyframe* keyframe);
  void ApplyPendingInline();
  void CullKeyframes(Keyframe* keyframe);
  bool HasQueued() const;

  SystemConfig config_;
  PinholeCamera pinhole_;
  ProjectionIntrinsics intrinsics_;
  ProjectionFusionParams fusion_params_;  // FuseByProjection's camera, chi2 tests, descriptor threshold, radius
  Map& map_;
  StageTimer& timer_;
  const MapperSchedule schedule_;
  const bool sequential_;  // schedule_ == kInline

  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::condition_variable idle_cv_;
  std::deque<Keyframe*> queue_;
  bool busy_ = false;
  bool finish_requested_ = false;
  std::exception_ptr thread_error_;  // first exception of the mapping thread
  std::atomic<bool> abort_ba_{false};
  // The keyframe between steps (1) and (3) and its BA job (null: BA skipped); frames left
  // until its result is due; lockstep: step (1) done, and step (3) allowed for the keyframes
  // inserted up to number apply_through_ (popped_: the number of the one being mapped).
  Keyframe* pending_keyframe_ = nullptr;
  std::unique_ptr<BundleAdjustmentJob> pending_job_;
  double pending_ms_ = 0;  // time spent on steps (1) and (2), for the local_mapping timer
  int pending_frames_left_ = 0;
  bool prepared_ = false;
  uint64_t inserted_ = 0, popped_ = 0, apply_through_ = 0;
  std::list<MapPoint*> recent_points_;
  size_t num_ba_ = 0;
  std::vector<double> ba_object_keyframes_;
  ObjectFusionStats object_fusion_stats_;
  std::thread thread_;
};

}  // namespace voom
