#pragma once
// What the tracker needs from local mapping (implemented in the mapping module, which
// depends on tracking, not the other way round).
#include <cstddef>

namespace voom {

class Keyframe;

class KeyframeSink {
 public:
  virtual ~KeyframeSink() = default;
  virtual void InsertKeyframe(Keyframe* keyframe) = 0;
  // True when local mapping is waiting for work (ORB-SLAM2's AcceptKeyFrames).
  virtual bool Idle() const = 0;
  virtual size_t QueueSize() const = 0;
  // Asks a running local BA to stop early because a new keyframe is coming.
  virtual void InterruptBundleAdjustment() = 0;
  // Blocks until local mapping has processed every queued keyframe.
  virtual void WaitUntilIdle() = 0;
};

}  // namespace voom
