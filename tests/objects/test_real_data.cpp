// The object pipeline on the real TUM chunk with ground-truth poses: filter, associate,
// add keyframes (depth initialisation, refinement, merging, culling). Checks robustness
// and plausibility against a noisy real detector, not accuracy.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/coco.h"
#include "voom/core/config.h"
#include "voom/io/detections.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/objects/object_map.h"

namespace voom {
namespace {

const Rigid3* NearestPose(const std::vector<StampedPose>& gt, double t, double max_dt) {
  const StampedPose* best = nullptr;
  for (const auto& p : gt) {
    if (std::abs(p.timestamp - t) <= max_dt && (!best || std::abs(p.timestamp - t) < std::abs(best->timestamp - t))) {
      best = &p;
    }
  }
  return best ? &best->world_from_cam : nullptr;
}

TEST(RealData, TumObjectMapWithGroundTruthPoses) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150/detections.json");
  const std::string dir = test::DataPath("tum_fr1_rpy_0_150");
  const SystemConfig config = SystemConfig::Load(dir + "/camera.yaml");
  const TumSequence sequence = TumSequence::Open(dir);
  const std::vector<StampedPose> gt = ReadTumTrajectory(sequence.GroundTruthPath());
  const DetectionFile detections = DetectionFile::Read(dir + "/detections.json");
  const PinholeCamera& camera = config.camera;

  ObjectMap map(ObjectMapOptions::FromConfig(config.objects));
  int keyframes = 0, associated = 0, kept_total = 0;
  int64_t point_id = 0;
  KeyframePoses poses;  // the keyframes' poses, as a map would give them
  for (size_t i = 0; i < sequence.size(); i += 6) {
    const Rigid3* world_from_cam = NearestPose(gt, sequence.entry(i).rgb_time, 0.02);
    if (!world_from_cam) continue;
    const FrameDetections* frame = detections.Find(sequence.entry(i).rgb_path);
    ASSERT_NE(frame, nullptr) << sequence.entry(i).rgb_path;
    KeyframeObjectsInput input;
    input.keyframe_id = int64_t(i);
    input.world_from_cam = *world_from_cam;
    poses[input.keyframe_id] = *world_from_cam;
    input.keyframe_poses = poses;
    input.camera = camera;
    input.depth = sequence.LoadDepth(i, config.depth_map_factor);
    // Map points: a 16 px grid of depth pixels (the frontend would give ORB points).
    for (int v = 8; v < input.depth.rows; v += 16) {
      for (int u = 8; u < input.depth.cols; u += 16) {
        const float z = input.depth.at<float>(v, u);
        if (!(z > 0.1f)) continue;
        const Eigen::Vector2d ideal = camera.Undistort({double(u), double(v)});
        input.map_points.push_back({point_id++, *world_from_cam * camera.Unproject(ideal, z), ideal});
      }
    }
    const FilterResult filtered = FilterDetections(frame->detections, camera, config.objects);
    kept_total += int(filtered.kept.size());
    input.detections = filtered.kept;
    input.associations = map.Associate(world_from_cam->Inverse(), camera, input.detections);
    for (int64_t a : input.associations) associated += a >= 0 ? 1 : 0;
    const KeyframeObjectsResult result = map.AddKeyframe(input);
    ASSERT_EQ(result.detection_objects.size(), input.detections.size());
    ++keyframes;
  }
  ASSERT_GE(keyframes, 20);
  const std::vector<Object> objects = map.Objects();
  std::map<std::string, int> categories;
  int multi_view = 0;
  for (const Object& o : objects) {
    EXPECT_TRUE(o.ellipsoid.IsFinite());
    EXPECT_GT(o.ellipsoid.axes.minCoeff(), 0.0);
    EXPECT_LT(o.ellipsoid.axes.maxCoeff(), 3.0) << "object " << o.id;
    // Objects are within the room seen by the camera (a few metres).
    EXPECT_LT((o.ellipsoid.center - gt.front().world_from_cam.translation()).norm(), 6.0);
    categories[CocoName(o.Category())]++;
    multi_view += o.NumKeyframes() >= 3 ? 1 : 0;
  }
  std::cout << "[ real TUM objects ] " << keyframes << " keyframes, " << kept_total << " kept detections, "
            << associated << " associated, " << objects.size() << " objects (" << multi_view
            << " seen in >= 3 keyframes):";
  for (const auto& [name, count] : categories) std::cout << " " << name << "=" << count;
  std::cout << "\n";
  // A desk scene with a handful of objects: most detections are re-identified, and the
  // map holds a plausible number of objects, several of them seen repeatedly.
  EXPECT_GT(associated, kept_total / 2);
  EXPECT_GE(int(objects.size()), 3);
  EXPECT_LE(int(objects.size()), 40);
  EXPECT_GE(multi_view, 3);
}

}  // namespace
}  // namespace voom
