#pragma once
// Tests only (not installed): fault injection into a System's threads, to test that an
// error anywhere reaches the caller as a documented voom::Error, and checks of the links
// between the map and the object landmarks.
#include <functional>
#include <string>
#include <vector>

#include "voom/system.h"

namespace voom {

struct SystemTestAccess {
  // From now on, `fault` runs in local mapping (where objects are updated, after bundle
  // adjustment) of the `keyframes`-th keyframe mapped and of every one after it: in the
  // mapping thread in the threaded modes. Call before the first Track().
  static void FailMappingAfterKeyframes(System& system, int keyframes, std::function<void()> fault);
  // From now on, `check` runs in local mapping before each keyframe's objects are updated
  // (after the previous keyframe's culling), with the map unlocked. Call before the first Track().
  static void BeforeEachObjectUpdate(System& system, std::function<void()> check);
  // What disagrees between the map and the object map, one line per problem (empty: all
  // agree): a live point attached to an object the object map lacks, the map's object ->
  // points index not matching the points' links (or naming a culled point), an object
  // observed from a culled keyframe, an object whose observing keyframes differ from the
  // map's object graph. Call with the map settled (between Track() calls, or from `check`).
  static std::vector<std::string> LandmarkLinkProblems(System& system);
};

}  // namespace voom
