#pragma once
// Tests only (not installed): fault injection into a System's threads, to test that an
// error anywhere reaches the caller as a documented voom::Error.
#include <functional>

#include "voom/system.h"

namespace voom {

struct SystemTestAccess {
  // From now on, `fault` runs in local mapping (where objects are updated, after bundle
  // adjustment) of the `keyframes`-th keyframe mapped and of every one after it: in the
  // mapping thread in the threaded modes. Call before the first Track().
  static void FailMappingAfterKeyframes(System& system, int keyframes, std::function<void()> fault);
};

}  // namespace voom
