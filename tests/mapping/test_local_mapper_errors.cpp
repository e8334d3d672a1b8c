// The local-mapping thread's exception boundary: an error thrown while mapping in the thread
// reaches the tracking thread (wait, insert, finish) instead of std::terminate.
#include <chrono>
#include <future>
#include <mutex>
#include <thread>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "voom/core/config.h"
#include "voom/core/timing.h"
#include "voom/map/map.h"
#include "voom/mapping/local_mapper.h"

namespace voom {
namespace {

SystemConfig SmallConfig() {
  SystemConfig config;
  config.camera.width = 64;
  config.camera.height = 48;
  config.camera.fx = config.camera.fy = 50;
  config.camera.cx = 32;
  config.camera.cy = 24;
  config.bf = 4;
  return config;
}

// A threaded mapper over an empty map.
class LocalMapperErrors : public ::testing::Test {
 protected:
  SystemConfig config = SmallConfig();
  Map map;
  StageTimer timer;
  LocalMapper mapper{config, map, timer, MapperSchedule::kFree};
};

TEST_F(LocalMapperErrors, ThreadErrorReachesTheCaller) {
  int calls = 0;
  mapper.after_bundle_adjustment = [&calls](Keyframe*) {
    ++calls;
    throw std::invalid_argument("object refinement failed");
  };
  Keyframe* first = map.AddKeyframe(0, 0.0, FrameFeatures{}, Rigid3());
  mapper.InsertKeyframe(first);
  try {
    mapper.WaitUntilIdle();
    FAIL() << "WaitUntilIdle() returned although the mapping thread threw";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "object refinement failed");
  }
  // The thread stopped: a further keyframe is refused with the same error, never processed.
  Keyframe* second = map.AddKeyframe(1, 0.1, FrameFeatures{}, Rigid3());
  EXPECT_THROW(mapper.InsertKeyframe(second), std::invalid_argument);
  EXPECT_THROW(mapper.Finish(), std::invalid_argument);
  EXPECT_EQ(calls, 1);
}

TEST_F(LocalMapperErrors, NoErrorNoThrow) {
  int calls = 0;
  mapper.after_bundle_adjustment = [&calls](Keyframe*) { ++calls; };
  mapper.InsertKeyframe(map.AddKeyframe(0, 0.0, FrameFeatures{}, Rigid3()));
  mapper.InsertKeyframe(map.AddKeyframe(1, 0.1, FrameFeatures{}, Rigid3()));
  EXPECT_NO_THROW(mapper.WaitUntilIdle());
  EXPECT_NO_THROW(mapper.Finish());
  EXPECT_EQ(calls, 2);
}

// The lockstep schedule releases a keyframe's step (3) (BA result, objects, culling) only at
// the fixed points: before the frame Mapping.bundleAdjustmentLag frames later, before the next
// keyframe, or when everything is waited for; never on its own.
TEST(LocalMapperLockstep, StepThreeRunsOnlyWhenReleased) {
  SystemConfig config = SmallConfig();
  config.mapping.bundle_adjustment_lag = 3;
  Map map;
  StageTimer timer;
  LocalMapper mapper{config, map, timer, MapperSchedule::kLockstep};
  std::vector<int> finished;  // keyframe ids in the order their step (3) ran
  std::mutex finished_mutex;
  auto count = [&] {
    std::lock_guard<std::mutex> lock(finished_mutex);
    return finished.size();
  };
  mapper.after_bundle_adjustment = [&](Keyframe* kf) {
    std::lock_guard<std::mutex> lock(finished_mutex);
    finished.push_back(kf->id);
  };
  mapper.InsertKeyframe(map.AddKeyframe(0, 0.0, FrameFeatures{}, Rigid3()));
  mapper.BeforeFrame();  // frame 1: waits for step (1) only
  EXPECT_TRUE(mapper.Idle());  // a keyframe waiting for its step (3) does not make mapping busy
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(count(), 0u) << "step (3) ran before it was due";
  mapper.BeforeFrame();  // frame 2
  EXPECT_EQ(count(), 0u);
  mapper.BeforeFrame();  // frame 3 = keyframe's frame + lag: released and joined
  EXPECT_EQ(count(), 1u);
  // A new keyframe first releases the pending one.
  mapper.InsertKeyframe(map.AddKeyframe(1, 0.1, FrameFeatures{}, Rigid3()));
  mapper.BeforeFrame();
  mapper.InsertKeyframe(map.AddKeyframe(2, 0.2, FrameFeatures{}, Rigid3()));
  EXPECT_EQ(count(), 2u);
  // WaitUntilIdle right after an insertion (the keyframe maybe not yet taken by the thread)
  // releases it too and returns.
  auto waited = std::async(std::launch::async, [&] { mapper.WaitUntilIdle(); });
  ASSERT_EQ(waited.wait_for(std::chrono::seconds(60)), std::future_status::ready) << "WaitUntilIdle hangs";
  EXPECT_EQ(count(), 3u);
  mapper.InsertKeyframe(map.AddKeyframe(3, 0.3, FrameFeatures{}, Rigid3()));
  mapper.Finish();  // releases the last one
  std::lock_guard<std::mutex> lock(finished_mutex);
  EXPECT_EQ(finished, (std::vector<int>{0, 1, 2, 3}));
}

}  // namespace
}  // namespace voom
