// Object-guided fusion (mapping): a keyframe that re-observes an object mapped long ago,
// from a drifted recent map, gets the object's old points back. Checked against a map built
// by hand with known geometry: the fused pose is the true one, the recent window is moved
// onto the old map by the drift's inverse, recent duplicates are merged into the old points,
// wrong matches (depth inconsistent with the rest) are left out, and the links stay
// consistent both ways.
#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "support/feature_views.h"
#include "voom/features/frame_features.h"
#include "voom/features/orb_extractor.h"
#include "voom/map/map.h"
#include "voom/mapping/object_point_fusion.h"
#include "voom/mapping/projection_fusion.h"

namespace voom {
namespace {

constexpr int kOld = 40;        // old points on the object
constexpr int kDuplicated = 25; // of them, re-created by the recent map at the new keyframe
constexpr int kWrong = 8;       // keypoints whose descriptor matches an old point, at a wrong depth

PinholeCamera Camera() {
  PinholeCamera c;
  c.fx = c.fy = 525;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

// The pose test of the fusion: the camera's intrinsics, bf = 40 (as View's u_right), and
// tracking's chi2 thresholds.
PoseConsensus Check() {
  const PinholeCamera c = Camera();
  return PoseConsensus(ProjectionIntrinsics::From(c, 40.0), PoseOptimizerOptions());
}

Descriptor RandomDescriptor(std::mt19937& rng) {
  Descriptor d;
  for (auto& byte : d) byte = uint8_t(rng());
  return d;
}

// `bits` distinct bits flipped: Hamming distance exactly `bits`.
Descriptor FlipBits(Descriptor d, int bits, std::mt19937& rng) {
  std::vector<int> order(256);
  for (int b = 0; b < 256; ++b) order[size_t(b)] = b;
  std::shuffle(order.begin(), order.end(), rng);
  for (int i = 0; i < bits; ++i) d[size_t(order[size_t(i)] / 8)] ^= uint8_t(1u << (order[size_t(i)] % 8));
  return d;
}

using test::SetGrid;
using test::View;

struct Scene {
  Map map;
  PinholeCamera camera = Camera();
  Rigid3 drift;  // drifted_from_true world
  Rigid3 new_true, recent_true;
  Keyframe* old_kf = nullptr;
  Keyframe* recent_kf = nullptr;
  Keyframe* new_kf = nullptr;
  std::vector<MapPoint*> old_points, duplicates, recent_only;
  std::vector<MapPoint*> copies;  // recent copies of old points only the recent keyframe holds
  std::vector<MapPoint*> background;  // old points off the object
  std::vector<Eigen::Vector3d> recent_only_true;
  ObjectPointCandidates set;
};

// Old keyframe at the identity sees the object (points ~1.5 m ahead). The recent map is
// drifted by `drift`: the recent and the new keyframe carry poses in the drifted world, and the
// recent points (duplicates of old ones, and points of their own) sit at drifted positions.
// With `recent_copies` the recent keyframe also holds drifted copies of the other old points
// (kDuplicated..kOld-1), which the new keyframe does not hold. With `background`, the old
// keyframe also sees that many points off the object (2-3 m away), which the new keyframe's
// features see too (after the wrong keypoints) but it holds none of them.
void Build(Scene& s, const Rigid3& drift, uint32_t seed, int keyframes_after_recent = 0, bool recent_copies = false,
           int background = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  s.drift = drift;
  std::vector<Eigen::Vector3d> world;
  std::vector<Descriptor> descriptors;
  for (int i = 0; i < kOld; ++i) {
    world.emplace_back(u(rng), u(rng), 1.5 + u(rng));
    descriptors.push_back(RandomDescriptor(rng));
  }
  std::vector<Eigen::Vector3d> old_world = world, background_world;
  std::vector<Descriptor> old_descriptors = descriptors, background_descriptors;
  for (int i = 0; i < background; ++i) {
    background_world.emplace_back(3 * u(rng), 2 * u(rng), 2.5 + 2 * u(rng));
    background_descriptors.push_back(RandomDescriptor(rng));
  }
  old_world.insert(old_world.end(), background_world.begin(), background_world.end());
  old_descriptors.insert(old_descriptors.end(), background_descriptors.begin(), background_descriptors.end());
  s.old_kf = s.map.AddKeyframe(0, 0.0, View(old_world, old_descriptors, Rigid3(), s.camera), Rigid3());
  // Keyframes in between (no points): the old points are 30 keyframes old at the new one.
  for (int k = 1; k < 28; ++k) s.map.AddKeyframe(k, 0.1 * k, FrameFeatures(), Rigid3());
  for (int i = 0; i < kOld; ++i) {
    MapPoint* p = s.map.AddPoint(world[size_t(i)], s.old_kf, 0);
    p->AddObservation(s.old_kf, i);
    s.old_kf->AddPoint(p, i);
    p->descriptor = descriptors[size_t(i)];
    s.map.SetPointObject(p, 7);
    s.old_points.push_back(p);
  }
  for (int i = 0; i < background; ++i) {
    MapPoint* p = s.map.AddPoint(background_world[size_t(i)], s.old_kf, 0);
    p->AddObservation(s.old_kf, kOld + i);
    s.old_kf->AddPoint(p, kOld + i);
    p->descriptor = background_descriptors[size_t(i)];
    s.background.push_back(p);
  }
  // Recent keyframe and the new one: true poses a little to the side, rotated.
  s.recent_true = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY())), Eigen::Vector3d(-0.1, 0, 0));
  s.new_true = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(-0.08, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.15, 0.02, 0));
  // Recent-only points: seen by both recent keyframes, not by the old one.
  std::vector<Eigen::Vector3d> own;
  std::vector<Descriptor> own_descriptors;
  for (int i = 0; i < 20; ++i) {
    own.emplace_back(u(rng), 0.3 + 0.5 * u(rng), 2.0 + u(rng));
    own_descriptors.push_back(RandomDescriptor(rng));
  }
  std::vector<Eigen::Vector3d> recent_world(world.begin(), world.begin() + kDuplicated);
  std::vector<Descriptor> recent_descriptors(descriptors.begin(), descriptors.begin() + kDuplicated);
  recent_world.insert(recent_world.end(), own.begin(), own.end());
  recent_descriptors.insert(recent_descriptors.end(), own_descriptors.begin(), own_descriptors.end());
  const int num_copies = recent_copies ? kOld - kDuplicated : 0;
  for (int c = 0; c < num_copies; ++c) {
    recent_world.push_back(world[size_t(kDuplicated + c)]);
    recent_descriptors.push_back(FlipBits(descriptors[size_t(kDuplicated + c)], 4, rng));
  }
  const Rigid3 true_from_drifted = drift.Inverse();
  s.recent_kf = s.map.AddKeyframe(50, 5.0, View(recent_world, recent_descriptors, s.recent_true, s.camera),
                                  s.recent_true * true_from_drifted);
  for (int k = 0; k < keyframes_after_recent; ++k) s.map.AddKeyframe(51 + k, 5.1 + 0.01 * k, FrameFeatures(), Rigid3());
  // The new keyframe sees every old point (slightly different descriptors) and the
  // recent-only points, then the wrong keypoints.
  std::vector<Eigen::Vector3d> new_world = world;
  std::vector<Descriptor> new_descriptors;
  for (const Descriptor& d : descriptors) new_descriptors.push_back(FlipBits(d, 6, rng));
  new_world.insert(new_world.end(), own.begin(), own.end());
  new_descriptors.insert(new_descriptors.end(), own_descriptors.begin(), own_descriptors.end());
  FrameFeatures f = View(new_world, new_descriptors, s.new_true, s.camera);
  for (int w = 0; w < kWrong; ++w) {
    // Matches old point kDuplicated + w by descriptor, but lies 0.3-1.35 m deeper, each by a different amount.
    const int target = kDuplicated + w;
    const Eigen::Vector3d pc = s.new_true * world[size_t(target)];
    const Eigen::Vector2d uv = s.camera.ProjectUndistorted(pc) + Eigen::Vector2d(30, 10);
    cv::KeyPoint kp(float(uv.x()), float(uv.y()), 31, -1, 0, 0);
    f.keypoints.push_back(kp);
    f.keypoints_undistorted.push_back(kp);
    f.descriptors.push_back(FlipBits(descriptors[size_t(target)], 12, rng));
    f.depth.push_back(float(pc.z() + 0.3 + 0.15 * w));
    f.u_right.push_back(0);
  }
  const FrameFeatures seen_background = View(background_world, background_descriptors, s.new_true, s.camera);
  for (size_t i = 0; i < background_world.size(); ++i) {
    f.keypoints.push_back(seen_background.keypoints[i]);
    f.keypoints_undistorted.push_back(seen_background.keypoints_undistorted[i]);
    f.descriptors.push_back(FlipBits(background_descriptors[i], 6, rng));
    f.depth.push_back(seen_background.depth[i]);
    f.u_right.push_back(seen_background.u_right[i]);
  }
  SetGrid(f);
  s.new_kf = s.map.AddKeyframe(60, 6.0, f, s.new_true * true_from_drifted);
  for (int i = 0; i < kDuplicated; ++i) {
    MapPoint* p = s.map.AddPoint(drift * world[size_t(i)], s.recent_kf, 50);
    p->descriptor = new_descriptors[size_t(i)];
    for (Keyframe* kf : {s.recent_kf, s.new_kf}) {
      p->AddObservation(kf, i);
      kf->AddPoint(p, i);
    }
    s.map.SetPointObject(p, 7);
    s.duplicates.push_back(p);
  }
  for (int i = 0; i < int(own.size()); ++i) {
    MapPoint* p = s.map.AddPoint(drift * own[size_t(i)], s.recent_kf, 50);
    p->descriptor = own_descriptors[size_t(i)];
    p->AddObservation(s.recent_kf, kDuplicated + i);
    s.recent_kf->AddPoint(p, kDuplicated + i);
    p->AddObservation(s.new_kf, kOld + i);
    s.new_kf->AddPoint(p, kOld + i);
    s.recent_only.push_back(p);
    s.recent_only_true.push_back(own[size_t(i)]);
  }
  for (int c = 0; c < num_copies; ++c) {
    const int index = kDuplicated + int(own.size()) + c;
    MapPoint* p = s.map.AddPoint(drift * world[size_t(kDuplicated + c)], s.recent_kf, 50);
    p->descriptor = recent_descriptors[size_t(index)];
    p->AddObservation(s.recent_kf, index);
    s.recent_kf->AddPoint(p, index);
    s.copies.push_back(p);
  }
  for (MapPoint* p : s.map.Points()) p->UpdateNormalAndDepth();
  for (Keyframe* kf : {s.old_kf, s.recent_kf, s.new_kf}) kf->UpdateConnections();
  for (size_t i = 0; i < s.new_kf->features.size() - size_t(background); ++i)
    if (i < size_t(kOld) || i >= size_t(kOld) + own.size()) s.set.keypoint_indices.push_back(int(i));
  s.set.points = s.map.PointsOfObject(7);
}

double PoseError(const Rigid3& a, const Rigid3& b) {
  const Rigid3 d = a * b.Inverse();
  return d.translation().norm() + Eigen::AngleAxisd(d.rotation()).angle();
}

void ExpectLinksBothWays(const Map& map) {
  for (Keyframe* kf : map.Keyframes()) {
    std::set<const MapPoint*> seen;
    for (size_t i = 0; i < kf->points.size(); ++i) {
      MapPoint* p = kf->points[i];
      if (!p || p->bad) continue;
      EXPECT_TRUE(seen.insert(p).second) << "point " << p->id << " twice in keyframe " << kf->id;
      EXPECT_EQ(p->IndexIn(kf), int(i)) << "point " << p->id << " keyframe " << kf->id;
    }
  }
  for (MapPoint* p : map.Points())
    for (const auto& [kf, index] : p->observations) EXPECT_EQ(kf->points[size_t(index)], p);
}

TEST(FitRigid, RecoversAKnownTransform) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  const Rigid3 truth(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())),
                     Eigen::Vector3d(0.3, -0.2, 1.1));
  std::vector<Eigen::Vector3d> a, b;
  for (int i = 0; i < 10; ++i) {
    a.emplace_back(u(rng), u(rng), u(rng));
    b.push_back(truth * a.back());
  }
  EXPECT_LT(PoseError(FitRigid(a, b), truth), 1e-9);
  EXPECT_LT(PoseError(FitRigid({a[0], a[1], a[2]}, {b[0], b[1], b[2]}), truth), 1e-9);
}

TEST(ObjectPointFusion, MovesTheDriftedWindowOntoTheOldMapAndMergesDuplicates) {
  Scene s;
  // 40 mm and 2 degrees of drift: several pixels at 1.5 m, out of reach of projection fusion.
  const Rigid3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                     Eigen::Vector3d(0.03, -0.01, 0.025));
  Build(s, drift, 11);
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  ASSERT_TRUE(r.accepted);
  EXPECT_TRUE(r.drifted);
  EXPECT_EQ(r.matches, kOld);  // the wrong keypoints lose to the right ones (same points)
  EXPECT_EQ(r.inliers, kOld - kDuplicated + kDuplicated);
  EXPECT_EQ(r.merged, kDuplicated);
  EXPECT_EQ(r.added, kOld - kDuplicated);
  // The correction is the drift's inverse: the new keyframe lands on its true pose. Every
  // keyframe after the old one (the last to see the old points) takes the share of its place
  // on the path, the recent one 28/29; the old keyframe stays.
  EXPECT_LT(PoseError(r.world_correction, drift.Inverse()), 1e-6);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, s.new_true), 1e-6);
  const double share = double(s.recent_kf->id - s.old_kf->id) / double(s.new_kf->id - s.old_kf->id);
  const Rigid3 recent_correction = Rigid3::Interpolate(Rigid3(), drift.Inverse(), share);
  EXPECT_LT(PoseError(s.recent_kf->cam_from_world, s.recent_true * drift.Inverse() * recent_correction.Inverse()),
            1e-6);
  EXPECT_GT(PoseError(s.recent_kf->cam_from_world, s.recent_true * drift.Inverse()), 1e-3);  // it moved
  EXPECT_LT(PoseError(s.old_kf->cam_from_world, Rigid3()), 1e-12);
  EXPECT_EQ(r.newest_old_keyframe, s.old_kf->id);
  EXPECT_EQ(r.corrected_keyframes, int(s.new_kf->id - s.old_kf->id));
  EXPECT_EQ(r.corrected_points, int(s.recent_only.size()));
  for (size_t i = 0; i < s.recent_only.size(); ++i)
    EXPECT_LT((s.recent_only[i]->position - recent_correction * (drift * s.recent_only_true[i])).norm(), 1e-6);
  // Every old point is now seen by the new keyframe at its own keypoint; the duplicates are gone
  // and their recent observations went to the old points.
  for (int i = 0; i < kOld; ++i) {
    EXPECT_EQ(s.old_points[size_t(i)]->IndexIn(s.new_kf), i);
    if (i < kDuplicated) {
      EXPECT_TRUE(s.duplicates[size_t(i)]->bad);
      EXPECT_EQ(s.old_points[size_t(i)]->IndexIn(s.recent_kf), i);
    }
  }
  // The wrong keypoints hold nothing.
  for (size_t i = size_t(kOld) + s.recent_only.size(); i < s.new_kf->points.size(); ++i)
    EXPECT_EQ(s.new_kf->points[i], nullptr);
  EXPECT_EQ(s.map.num_world_corrections(), 1u);
  EXPECT_LT(PoseError(s.map.world_corrections(), drift.Inverse()), 1e-6);
  EXPECT_EQ(s.map.PointsOfObject(7).size(), size_t(kOld));
  ExpectLinksBothWays(s.map);
  // The new keyframe is now connected to the old one through the fused points.
  EXPECT_EQ(s.new_kf->connections.count(s.old_kf), 1u);
}

ProjectionFusionParams FusionParams() {
  ProjectionFusionParams params;
  params.camera = Camera();
  params.intrinsics = ProjectionIntrinsics::From(Camera(), 40.0);
  return params;
}

TEST(ObjectPointFusion, TheCorrectedWindowsCopiesOfOldPointsMergeIntoThem) {
  // The recent keyframe holds 15 drifted copies of old points the new keyframe does not see
  // (tracking re-mapped the place while drifted). The correction moves them with it, next to
  // the old points, but only the new keyframe's duplicates are merged there; the window's
  // fusion against the old map merges the rest.
  Scene s;
  const Rigid3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                     Eigen::Vector3d(0.03, -0.01, 0.025));
  Build(s, drift, 11, 0, true);
  ASSERT_EQ(s.copies.size(), size_t(kOld - kDuplicated));
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  ASSERT_TRUE(r.accepted);
  ASSERT_TRUE(r.drifted);
  EXPECT_EQ(r.merged, kDuplicated);
  for (MapPoint* p : s.copies) EXPECT_FALSE(p->bad) << "the correction alone merged copy " << p->id;
  const size_t points_before = s.map.NumPoints();
  const int fused = FuseCorrectedWindow(s.map, s.new_kf, r.newest_old_keyframe, 10, 5, FusionParams());
  EXPECT_EQ(fused, kOld - kDuplicated);
  EXPECT_EQ(s.map.NumPoints(), points_before - s.copies.size());
  for (int c = 0; c < kOld - kDuplicated; ++c) {
    EXPECT_TRUE(s.copies[size_t(c)]->bad);
    // The old point now holds the copy's keypoint of the recent keyframe.
    EXPECT_EQ(s.old_points[size_t(kDuplicated + c)]->IndexIn(s.recent_kf),
              kDuplicated + int(s.recent_only.size()) + c);
  }
  for (MapPoint* p : s.recent_only) EXPECT_FALSE(p->bad);
  EXPECT_EQ(s.recent_kf->connections.at(s.old_kf), kOld);
  ExpectLinksBothWays(s.map);
}

TEST(ObjectPointFusion, TheWindowsFusionLeavesCopiesAWrongCorrectionLeftApart) {
  // The same scene, but the recent keyframe sits 30 mm off after the correction (as after a
  // wrong one): its copies project 10 px from the old points and nothing merges.
  Scene s;
  const Rigid3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                     Eigen::Vector3d(0.03, -0.01, 0.025));
  Build(s, drift, 11, 0, true);
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  ASSERT_TRUE(r.drifted);
  s.recent_kf->cam_from_world = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.03, 0, 0)) * s.recent_kf->cam_from_world;
  EXPECT_EQ(FuseCorrectedWindow(s.map, s.new_kf, r.newest_old_keyframe, 10, 5, FusionParams()), 0);
  for (MapPoint* p : s.copies) EXPECT_FALSE(p->bad);
  ExpectLinksBothWays(s.map);
}

// confirm_correction as local mapping sets it (Mapping.confirmCorrectionByOldMap), recording the vote.
ObjectFusionOptions ConfirmedByTheOldMap(OldMapVote* vote) {
  ObjectFusionOptions options;
  options.confirm_correction = [vote](const Keyframe& kf, const Rigid3& corrected, int64_t newest_old,
                                      const std::vector<Keyframe*>& observers) {
    *vote = VoteOfTheOldMap(kf.features, kf.cam_from_world, corrected, newest_old, observers, 10, 5, FusionParams());
    return vote->Confirms();
  };
  return options;
}

constexpr int kBackground = 60;

TEST(ObjectPointFusion, TheOldMapConfirmsARealDrift) {
  // The old keyframe also sees 60 points off the object. At the corrected (true) pose all 100
  // of its points match the new keyframe's keypoints; at the drifted one (40 mm, 2 degrees:
  // about 20 px at 1.5 m) none does.
  Scene s;
  const Rigid3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                     Eigen::Vector3d(0.03, -0.01, 0.025));
  Build(s, drift, 11, 0, false, kBackground);
  OldMapVote vote;
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ConfirmedByTheOldMap(&vote));
  ASSERT_TRUE(r.accepted);
  EXPECT_TRUE(r.drifted);
  EXPECT_FALSE(r.correction_refused);
  EXPECT_EQ(vote.old_points, size_t(kOld + kBackground));
  EXPECT_EQ(vote.at_corrected, kOld + kBackground);
  EXPECT_EQ(vote.at_own, 0);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, s.new_true), 1e-6);
  EXPECT_EQ(r.merged, kDuplicated);
  ExpectLinksBothWays(s.map);
}

TEST(ObjectPointFusion, TheOldMapRefusesTheCorrectionOfAWrongCopyOfTheObject) {
  // No drift, but the object's old points sit 40 mm and 2 degrees off the rest of the old map
  // (a copy of the object that is itself off): they agree on a wrong pose for the new keyframe.
  // Alone they would move the recent window; the old map's 60 other points match the new
  // keyframe at its own pose, not at theirs, and nothing moves.
  const Rigid3 off(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                   Eigen::Vector3d(0.03, -0.01, 0.025));
  for (bool confirm : {false, true}) {
    SCOPED_TRACE(confirm ? "confirmed by the old map" : "objects alone");
    Scene s;
    Build(s, Rigid3(), 17, 0, false, kBackground);
    for (MapPoint* p : s.old_points) {
      p->position = off * p->position;
      p->UpdateNormalAndDepth();
    }
    const Rigid3 before = s.new_kf->cam_from_world, recent_before = s.recent_kf->cam_from_world;
    OldMapVote vote;
    const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(),
                                                  confirm ? ConfirmedByTheOldMap(&vote) : ObjectFusionOptions());
    EXPECT_TRUE(r.drifted);
    if (!confirm) {
      EXPECT_TRUE(r.accepted);
      EXPECT_GT(r.corrected_keyframes, 0);
      EXPECT_GT(PoseError(s.new_kf->cam_from_world, before), 0.03);
      continue;
    }
    EXPECT_TRUE(r.correction_refused);
    EXPECT_FALSE(r.accepted);
    EXPECT_EQ(vote.at_own, kBackground);
    EXPECT_EQ(vote.at_corrected, kOld);
    EXPECT_EQ(r.added + r.merged + r.corrected_keyframes, 0);
    EXPECT_EQ(s.map.num_world_corrections(), 0u);
    EXPECT_LT(PoseError(s.new_kf->cam_from_world, before), 1e-12);
    EXPECT_LT(PoseError(s.recent_kf->cam_from_world, recent_before), 1e-12);
    for (MapPoint* p : s.duplicates) EXPECT_FALSE(p->bad);
  }
}

TEST(ObjectPointFusion, WrongMatchesAloneFuseNothing) {
  Scene s;
  Build(s, Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.03, 0, 0)), 12);
  // Only the wrong keypoints are offered: their depths are mutually inconsistent.
  ObjectPointCandidates wrong;
  for (size_t i = size_t(kOld) + s.recent_only.size(); i < s.new_kf->features.size(); ++i)
    wrong.keypoint_indices.push_back(int(i));
  wrong.points = s.set.points;
  ObjectFusionOptions options;
  options.min_inliers = 5;
  const Rigid3 before = s.new_kf->cam_from_world;
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {wrong}, s.camera, Check(), options);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.added + r.merged, 0);
  EXPECT_EQ(s.map.num_world_corrections(), 0u);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, before), 1e-12);
}

TEST(ObjectPointFusion, RefusesACorrectionLargerThanDrift) {
  Scene s;
  Build(s, Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.5, 0, 0)), 13);
  const Rigid3 before = s.new_kf->cam_from_world;
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.added + r.merged, 0);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, before), 1e-12);
  for (MapPoint* p : s.duplicates) EXPECT_FALSE(p->bad);
}

TEST(ObjectPointFusion, PrefersTheOlderOfTwoConsistentVersions) {
  // The recent duplicates are old enough to take part (9 keyframes) and tracking matched them
  // (25 points, all consistent with the drifted pose); 15 old points 37 keyframes old match by
  // descriptor. The older version is taken: the window moves onto it.
  Scene s;
  const Rigid3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitX())), Eigen::Vector3d(0.04, 0, 0));
  Build(s, drift, 15, 8);
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  ASSERT_TRUE(r.accepted) << r.matches << " matches";
  EXPECT_EQ(r.matches, kOld) << s.new_kf->id << " " << s.duplicates[0]->first_keyframe_id;
  EXPECT_EQ(r.inliers, kOld - kDuplicated);
  EXPECT_TRUE(r.drifted);
  EXPECT_EQ(r.added, kOld - kDuplicated);
  EXPECT_EQ(r.merged, 0);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, s.new_true), 1e-6);
  // The duplicates moved with the recent keyframe that made them, towards the old points they
  // copy (by its share of the correction, 28/37).
  const double share = double(s.recent_kf->id - s.old_kf->id) / double(s.new_kf->id - s.old_kf->id);
  const Rigid3 recent_correction = Rigid3::Interpolate(Rigid3(), drift.Inverse(), share);
  for (int i = 0; i < kDuplicated; ++i)
    EXPECT_LT((s.duplicates[size_t(i)]->position - recent_correction * (drift * s.old_points[size_t(i)]->position)).norm(),
              1e-6);
  ExpectLinksBothWays(s.map);
}

TEST(ObjectPointFusion, WithoutDriftOnlyConsistentMatchesAreFusedAndNothingMoves) {
  Scene s;
  Build(s, Rigid3(), 16);
  const std::vector<Rigid3> before = {s.old_kf->cam_from_world, s.recent_kf->cam_from_world,
                                      s.new_kf->cam_from_world};
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), ObjectFusionOptions());
  ASSERT_TRUE(r.accepted);
  EXPECT_FALSE(r.drifted);
  EXPECT_EQ(r.merged, kDuplicated);
  EXPECT_EQ(r.added, kOld - kDuplicated);
  EXPECT_EQ(s.map.num_world_corrections(), 0u);
  EXPECT_LT(PoseError(s.new_kf->cam_from_world, before[2]), 1e-12);
  EXPECT_LT(PoseError(s.recent_kf->cam_from_world, before[1]), 1e-12);
  ExpectLinksBothWays(s.map);
}

TEST(ObjectPointFusion, RecentPointsAreNotOld) {
  // With the default age limit, points first seen 5 or fewer keyframes ago are not offered.
  Scene s;
  Build(s, Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.03, 0, 0)), 14);
  ObjectFusionOptions options;
  options.min_age_keyframes = s.new_kf->id - s.old_kf->id + 1;
  const ObjectFusionResult r = FuseObjectPoints(s.map, s.new_kf, {s.set}, s.camera, Check(), options);
  EXPECT_EQ(r.matches, 0);
  EXPECT_FALSE(r.accepted);
}

}  // namespace
}  // namespace voom
