#pragma once
// ORB-SLAM2-style local mapping (no loop closure): keyframe insertion, recent map point
// culling, new points by triangulation with covisible keyframes, fusion of duplicates,
// local bundle adjustment and redundant-keyframe culling. Runs in its own thread, or
// inline (`sequential`) for deterministic runs. Objects plug in through
// `extra_ba_keyframes`: keyframes retrieved through the object graph join local BA.
#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <list>
#include <mutex>
#include <exception>
#include <thread>
#include <vector>

#include "voom/core/config.h"
#include "voom/core/timing.h"
#include "voom/map/map.h"
#include "voom/tracking/keyframe_sink.h"
#include "voom/tracking/pose_optimizer.h"

namespace voom {

class LocalMapper : public KeyFrameSink {
 public:
  LocalMapper(const SystemConfig& config, Map& map, StageTimer& timer, bool sequential);
  ~LocalMapper() override;

  void InsertKeyFrame(KeyFrame* keyframe) override;
  bool Idle() const override;
  size_t QueueSize() const override;
  void InterruptBundleAdjustment() override { abort_ba_ = true; }
  void WaitUntilIdle() override;

  // Processes everything queued and stops the thread. An exception thrown while mapping in the
  // thread is rethrown here, by WaitUntilIdle() and by the next InsertKeyFrame().
  void Finish();
  // True once the mapping thread has stopped on an error (the one the calls above rethrow),
  // so a caller can tell that error from its own thread's.
  bool Failed() const;

  // Hook (objects): extra keyframes for the local BA of `keyframe`, called with the map
  // locked. They are optimised with the local window.
  std::function<std::vector<KeyFrame*>(KeyFrame* keyframe)> extra_ba_keyframes;
  // Hook (objects): called for every keyframe after local BA (or where it would run), with
  // the map unlocked.
  std::function<void(KeyFrame* keyframe)> after_bundle_adjustment;
  // Hook (objects): called for a keyframe just culled, with the map locked.
  std::function<void(KeyFrame* keyframe)> on_keyframe_culled;

  size_t num_bundle_adjustments() const { return num_ba_; }

 private:
  void Loop();
  void StopThread();
  void RethrowThreadError() const;  // with queue_mutex_ held
  void ProcessKeyFrame(KeyFrame* keyframe);
  void InsertIntoMap(KeyFrame* keyframe);
  void CullRecentPoints(KeyFrame* keyframe);
  void CreateNewPoints(KeyFrame* keyframe);
  void FuseWithNeighbours(KeyFrame* keyframe);
  // Projects `points` into `keyframe` and merges them with its points (ORB-SLAM2 Fuse).
  int Fuse(KeyFrame* keyframe, const std::vector<MapPoint*>& points, float radius);
  // Chi-square test of a projection (u, v, u_right) against keypoint `index` of `f`,
  // stereo-style (u_right weighted as in BA) when the keypoint has depth. T is the
  // caller's precision.
  template <typename T>
  bool WithinChi2(const FrameFeatures& f, size_t index, T u, T v, T u_right) const;
  void LocalBundleAdjustment(KeyFrame* keyframe);
  void CullKeyFrames(KeyFrame* keyframe);
  bool HasQueued() const;

  SystemConfig config_;
  PinholeCamera pinhole_;
  ProjectionIntrinsics intrinsics_;
  Map& map_;
  StageTimer& timer_;
  const bool sequential_;

  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::condition_variable idle_cv_;
  std::deque<KeyFrame*> queue_;
  bool busy_ = false;
  bool finish_requested_ = false;
  std::exception_ptr thread_error_;  // first exception of the mapping thread
  std::atomic<bool> abort_ba_{false};
  std::list<MapPoint*> recent_points_;
  size_t num_ba_ = 0;
  std::thread thread_;
};

}  // namespace voom
