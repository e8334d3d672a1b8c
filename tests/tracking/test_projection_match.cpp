// The old map's vote between two poses of a frame (tracking/projection_match.h), as tracking
// asks it before a frame takes the pose its objects' old points agree on (Tracker snap,
// Tracking.confirmSnapByMap). Checked on a map built by hand: an old keyframe sees an object
// (40 points ~1.5 m ahead) and 60 points of the room behind it; the frame's keypoints are
// those points seen from its true pose.
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "support/feature_views.h"
#include "voom/features/frame_features.h"
#include "voom/map/map.h"
#include "voom/tracking/projection_match.h"

namespace voom {
namespace {

constexpr int kObject = 40;
constexpr int kRoom = 60;

PinholeCamera Camera() {
  PinholeCamera c;
  c.fx = c.fy = 525;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

ProjectionFusionParams Params() {
  TrackingOptions tracking;
  return ProjectionFusionParams::FromTracking(Camera(), ProjectionIntrinsics::From(Camera(), 40.0), tracking);
}

// The views' keypoints (support/feature_views.h) with this camera.
FrameFeatures View(const std::vector<Eigen::Vector3d>& points, const std::vector<Descriptor>& descriptors,
                   const Rigid3& cam_from_world) {
  return test::View(points, descriptors, cam_from_world, Camera());
}

struct Scene {
  Map map;
  std::vector<Eigen::Vector3d> world;  // true positions: the object's, then the room's
  std::vector<Descriptor> descriptors;
  Keyframe* old_kf = nullptr;
  std::vector<MapPoint*> object, room;
  Rigid3 frame_true;
  FrameFeatures frame;  // the frame's view of every point from frame_true
};

// The old keyframe at the identity holds every point; a second old keyframe (id 1) sees the
// object only. `object_off` moves the object's map points off the true geometry (a copy of
// the object that is itself off).
void Build(Scene& s, const Rigid3& object_off = Rigid3()) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  for (int i = 0; i < kObject; ++i) s.world.emplace_back(u(rng), u(rng), 1.5 + u(rng));
  for (int i = 0; i < kRoom; ++i) s.world.emplace_back(3 * u(rng), 2 * u(rng), 2.5 + 2 * u(rng));
  for (size_t i = 0; i < s.world.size(); ++i) {
    Descriptor d;
    for (auto& byte : d) byte = uint8_t(rng());
    s.descriptors.push_back(d);
  }
  s.old_kf = s.map.AddKeyframe(0, 0.0, View(s.world, s.descriptors, Rigid3()), Rigid3());
  const std::vector<Eigen::Vector3d> object_world(s.world.begin(), s.world.begin() + kObject);
  const Rigid3 second_pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.05, 0, 0));
  Keyframe* second = s.map.AddKeyframe(1, 0.1, View(object_world, s.descriptors, second_pose), second_pose);
  for (int i = 0; i < kObject + kRoom; ++i) {
    const bool on_object = i < kObject;
    MapPoint* p = s.map.AddPoint(on_object ? object_off * s.world[size_t(i)] : s.world[size_t(i)], s.old_kf, 0);
    p->descriptor = s.descriptors[size_t(i)];
    p->AddObservation(s.old_kf, i);
    s.old_kf->AddPoint(p, i);
    if (on_object) {
      p->AddObservation(second, i);
      second->AddPoint(p, i);
    }
    p->UpdateNormalAndDepth();
    (on_object ? s.object : s.room).push_back(p);
  }
  s.old_kf->UpdateConnections();
  second->UpdateConnections();
  s.frame_true = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(-0.08, Eigen::Vector3d::UnitY())),
                        Eigen::Vector3d(0.12, 0.02, 0));
  s.frame = View(s.world, s.descriptors, s.frame_true);
}

std::vector<const MapPoint*> Agreeing(const Scene& s) { return {s.object.begin(), s.object.end()}; }

// 40 mm and 2 degrees: about 20 px at 1.5 m.
const Rigid3 kOff(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                  Eigen::Vector3d(0.03, -0.01, 0.025));

TEST(ProjectionMatch, ObserversComeMostObservationsFirstAndOnlyUpToTheNewest) {
  Scene s;
  Build(s);
  // The object's points: both keyframes see all 40 (ties by id); the room's: only the first.
  std::vector<const MapPoint*> points = Agreeing(s);
  points.push_back(s.room[0]);
  const std::vector<Keyframe*> observers = ObserversByCount(points, 1);
  ASSERT_EQ(observers.size(), 2u);
  EXPECT_EQ(observers[0]->id, 0);
  EXPECT_EQ(observers[1]->id, 1);
  EXPECT_EQ(ObserversByCount(points, 0).size(), 1u);
  const std::vector<Keyframe*> room_first = ObserversByCount({s.room.begin(), s.room.end()}, 5);
  ASSERT_EQ(room_first.size(), 1u);
  EXPECT_EQ(room_first[0], s.old_kf);
}

TEST(ProjectionMatch, TheMapConfirmsTheObjectsPoseOfAFrameWhoseOwnPoseIsOff) {
  // The frame's own pose locked 40 mm off (a blurred frame); the object's points agree on the
  // true one. Every old point matches there, none at the frame's own pose.
  Scene s;
  Build(s);
  const Rigid3 own = kOff * s.frame_true;
  const OldMapVote vote = VoteOfTheOldMap(s.frame, own, s.frame_true, 1, ObserversByCount(Agreeing(s), 1), 10, 5, Params());
  EXPECT_EQ(vote.old_points, size_t(kObject + kRoom));
  EXPECT_EQ(vote.at_corrected, kObject + kRoom);
  EXPECT_EQ(vote.at_own, 0);
  EXPECT_TRUE(vote.Confirms());
}

TEST(ProjectionMatch, TheMapRefusesThePoseOfAWrongCopyOfTheObject) {
  // The object's map points sit 40 mm off the room's: they agree on a pose 40 mm off the
  // frame's true one. The frame keeps its own pose: the room's 60 points match there, only the
  // object's 40 at theirs.
  Scene s;
  Build(s, kOff);
  const Rigid3 proposed = s.frame_true * kOff.Inverse();  // explains the copy exactly
  const OldMapVote vote =
      VoteOfTheOldMap(s.frame, s.frame_true, proposed, 1, ObserversByCount(Agreeing(s), 1), 10, 5, Params());
  EXPECT_EQ(vote.at_own, kRoom);
  EXPECT_EQ(vote.at_corrected, kObject);
  EXPECT_FALSE(vote.Confirms());
  // A near tie is no confirmation either: 100 against 90 is within two standard deviations.
  EXPECT_FALSE((OldMapVote{0, 100, 90}).Confirms());
  EXPECT_TRUE((OldMapVote{0, 100, 60}).Confirms());
}

TEST(ProjectionMatch, KeyframesAfterTheNewestDoNotVote) {
  // A drifted recent keyframe (id 5) holds its own copy of the room, where the frame's own pose
  // (40 mm off) sees it. Voting, it matches the frame at its own pose; with the newest at the
  // old keyframes it has no say.
  Scene s;
  Build(s);
  const Rigid3 own = kOff * s.frame_true;
  const Rigid3 copy_from_true = own.Inverse() * s.frame_true;  // own * copy = frame_true * true
  std::vector<Eigen::Vector3d> copy_world;
  for (int i = kObject; i < kObject + kRoom; ++i) copy_world.push_back(copy_from_true * s.world[size_t(i)]);
  const std::vector<Descriptor> copy_descriptors(s.descriptors.begin() + kObject, s.descriptors.end());
  Keyframe* recent = s.map.AddKeyframe(5, 1.0, View(copy_world, copy_descriptors, own), own);
  for (size_t i = 0; i < copy_world.size(); ++i) {
    MapPoint* p = s.map.AddPoint(copy_world[i], recent, 5);
    p->descriptor = copy_descriptors[i];
    p->AddObservation(recent, int(i));
    recent->AddPoint(p, int(i));
    p->UpdateNormalAndDepth();
  }
  const std::vector<Keyframe*> observers = {recent, s.old_kf};
  const OldMapVote with_recent = VoteOfTheOldMap(s.frame, own, s.frame_true, 5, observers, 10, 5, Params());
  EXPECT_EQ(with_recent.old_points, size_t(kObject + 2 * kRoom));
  EXPECT_EQ(with_recent.at_own, kRoom);
  EXPECT_EQ(with_recent.at_corrected, kObject + kRoom);
  const OldMapVote old_only = VoteOfTheOldMap(s.frame, own, s.frame_true, 1, observers, 10, 5, Params());
  EXPECT_EQ(old_only.old_points, size_t(kObject + kRoom));
  EXPECT_EQ(old_only.at_own, 0);
  EXPECT_EQ(old_only.at_corrected, kObject + kRoom);
  EXPECT_TRUE(old_only.Confirms());
}

}  // namespace
}  // namespace voom
