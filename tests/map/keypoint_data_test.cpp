// ToKeypointData: a keyframe's keypoint as the map file stores it.
#include <gtest/gtest.h>

#include "voom/features/frame_features.h"
#include "voom/map/map.h"

namespace voom {
namespace {

TEST(KeypointData, CarriesTheUndistortedKeypointAndItsDepth) {
  FrameFeatures f;
  f.keypoints = {cv::KeyPoint(10.5f, 20.25f, 31, 45.0f, 0, 2), cv::KeyPoint(100, 200, 31, 270.0f, 0, 0)};
  f.keypoints_undistorted = {cv::KeyPoint(11.0f, 19.5f, 31, 45.0f, 0, 2), cv::KeyPoint(99.5f, 201, 31, 270.0f, 0, 0)};
  f.depth = {1.25f, 0.0f};
  f.u_right = {11.0f - 40.0f / 1.25f, -1.0f};
  const KeypointData with_depth = ToKeypointData(f, 0);
  EXPECT_EQ(with_depth.u, 11.0f);
  EXPECT_EQ(with_depth.v, 19.5f);
  EXPECT_EQ(with_depth.octave, 2);
  EXPECT_EQ(with_depth.angle, 45.0f);
  EXPECT_EQ(with_depth.depth, 1.25f);
  EXPECT_EQ(with_depth.u_right, f.u_right[0]);
  const KeypointData without = ToKeypointData(f, 1);
  EXPECT_EQ(without.u, 99.5f);
  EXPECT_EQ(without.octave, 0);
  EXPECT_EQ(without.depth, -1.0f);
  EXPECT_EQ(without.u_right, -1.0f);
}

}  // namespace
}  // namespace voom
