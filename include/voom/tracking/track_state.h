#pragma once
// The result of tracking one frame: what Tracker::Track returns and what voom::System
// reports (include/voom/system.h).

namespace voom {

enum class TrackState {
  kNotInitialised,  // no map yet (the first frame with enough depth starts it)
  kOk,              // tracked
  kRelocalised,     // tracked, after being lost
  kLost,            // not tracked: the frame has no pose and is left out of Trajectory()
};
const char* ToString(TrackState state);  // "not_initialised", "ok", "relocalised", "lost"

}  // namespace voom
