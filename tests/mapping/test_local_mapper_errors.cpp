// The local-mapping thread's exception boundary: an error thrown while mapping in the thread
// reaches the tracking thread (wait, insert, finish) instead of std::terminate.
#include <stdexcept>
#include <string>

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
  mapper.after_bundle_adjustment = [&calls](KeyFrame*) {
    ++calls;
    throw std::invalid_argument("object refinement failed");
  };
  KeyFrame* first = map.AddKeyFrame(0, 0.0, FrameFeatures{}, Rigid3());
  mapper.InsertKeyFrame(first);
  try {
    mapper.WaitUntilIdle();
    FAIL() << "WaitUntilIdle() returned although the mapping thread threw";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "object refinement failed");
  }
  // The thread stopped: a further keyframe is refused with the same error, never processed.
  KeyFrame* second = map.AddKeyFrame(1, 0.1, FrameFeatures{}, Rigid3());
  EXPECT_THROW(mapper.InsertKeyFrame(second), std::invalid_argument);
  EXPECT_THROW(mapper.Finish(), std::invalid_argument);
  EXPECT_EQ(calls, 1);
}

TEST_F(LocalMapperErrors, NoErrorNoThrow) {
  int calls = 0;
  mapper.after_bundle_adjustment = [&calls](KeyFrame*) { ++calls; };
  mapper.InsertKeyFrame(map.AddKeyFrame(0, 0.0, FrameFeatures{}, Rigid3()));
  mapper.InsertKeyFrame(map.AddKeyFrame(1, 0.1, FrameFeatures{}, Rigid3()));
  EXPECT_NO_THROW(mapper.WaitUntilIdle());
  EXPECT_NO_THROW(mapper.Finish());
  EXPECT_EQ(calls, 2);
}

}  // namespace
}  // namespace voom
