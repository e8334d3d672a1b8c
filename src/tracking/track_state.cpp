#include "voom/tracking/track_state.h"

namespace voom {

const char* ToString(TrackState state) {
  switch (state) {
    case TrackState::kNotInitialised:
      return "not_initialised";
    case TrackState::kOk:
      return "ok";
    case TrackState::kRelocalised:
      return "relocalised";
    case TrackState::kLost:
      return "lost";
  }
  return "unknown";
}

}  // namespace voom
