// The point-object link kept by Map: MapPoint::object_id() is its one record and the map's
// object -> points index follows it through attachment, point culling and fusion, object
// merging and removal, and keyframe culling.
#include <cstdint>
#include <map>
#include <random>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "voom/features/frame_features.h"
#include "voom/map/map.h"

namespace voom {
namespace {

constexpr int kKeypoints = 40;

FrameFeatures Features() {
  FrameFeatures f;
  f.keypoints.assign(kKeypoints, cv::KeyPoint(10, 10, 31));
  f.keypoints_undistorted = f.keypoints;
  f.descriptors.assign(kKeypoints, Descriptor{});
  f.depth.assign(kKeypoints, 1.0f);
  f.u_right.assign(kKeypoints, 0.0f);
  return f;
}

// Every live point named by the index carries the object's id, every live point with an
// object is in that object's index, and no culled point is attached.
void ExpectLinksConsistent(const Map& map, const std::vector<MapPoint*>& every_point, const char* where) {
  SCOPED_TRACE(where);
  std::map<int64_t, std::set<int64_t>> from_points;
  for (MapPoint* p : map.Points()) {
    if (p->object_id() >= 0) from_points[p->object_id()].insert(p->id);
  }
  std::set<int64_t> objects;
  for (const auto& [object, ids] : from_points) objects.insert(object);
  for (MapPoint* p : every_point) {
    if (p->bad) { EXPECT_EQ(p->object_id(), -1) << "culled point " << p->id << " still attached"; }
  }
  for (int64_t object = 0; object < 12; ++object) {
    std::set<int64_t> indexed;
    for (MapPoint* p : map.PointsOfObject(object)) {
      EXPECT_FALSE(p->bad) << "culled point " << p->id << " in the index of object " << object;
      EXPECT_EQ(p->object_id(), object);
      indexed.insert(p->id);
    }
    EXPECT_EQ(indexed, from_points[object]) << "object " << object;
  }
}

TEST(PointObjectLink, FollowsCullingFusionMergingAndRemoval) {
  Map map;
  std::vector<Keyframe*> keyframes;
  for (int i = 0; i < 4; ++i) keyframes.push_back(map.AddKeyframe(i, 0.1 * i, Features(), Rigid3()));
  std::vector<MapPoint*> points;
  for (int i = 0; i < 8; ++i) {
    MapPoint* p = map.AddPoint(Eigen::Vector3d(0, 0, 1), keyframes[1], 1);
    // Each point is seen by keyframes 1 and 2 (a point left with one depth observation is culled).
    for (int k : {1, 2}) {
      p->AddObservation(keyframes[size_t(k)], i);
      keyframes[size_t(k)]->AddPoint(p, i);
    }
    points.push_back(p);
  }
  for (int i = 0; i < 6; ++i) map.SetPointObject(points[size_t(i)], i < 3 ? 1 : 2);
  ExpectLinksConsistent(map, points, "attached");
  EXPECT_EQ(map.PointsOfObject(1).size(), 3u);

  map.SetPointObject(points[2], 2);  // moved to another object
  ExpectLinksConsistent(map, points, "moved");
  EXPECT_EQ(map.PointsOfObject(2).size(), 4u);

  map.ErasePoint(points[0]);  // point culling
  ExpectLinksConsistent(map, points, "point culled");
  EXPECT_EQ(map.PointsOfObject(1).size(), 1u);

  map.ReplacePoint(points[3], points[6]);  // fusion: the replaced point leaves, the other keeps its link
  ExpectLinksConsistent(map, points, "points fused");
  EXPECT_EQ(points[6]->object_id(), -1);

  map.MergeObjects(1, 2);
  ExpectLinksConsistent(map, points, "objects merged");
  EXPECT_TRUE(map.PointsOfObject(1).empty());
  EXPECT_EQ(points[1]->object_id(), 2);

  map.SetPointObject(points[7], 3);
  map.RemoveObject(2);
  ExpectLinksConsistent(map, points, "object removed");
  EXPECT_TRUE(map.PointsOfObject(2).empty());
  EXPECT_EQ(points[7]->object_id(), 3);

  map.EraseKeyframe(keyframes[2]);  // leaves points[7] with one observation: culled with it
  ExpectLinksConsistent(map, points, "keyframe culled");
  EXPECT_TRUE(points[7]->bad);
  EXPECT_TRUE(map.PointsOfObject(3).empty());

  map.SetPointObject(points[7], 4);  // a culled point is not attached again
  EXPECT_EQ(points[7]->object_id(), -1);
  EXPECT_TRUE(map.PointsOfObject(4).empty());
  // The map file's picture carries the link of every live point.
  for (const MapPointData& d : map.ToData().points) EXPECT_EQ(d.object_id, map.FindPoint(d.id)->object_id());
}

// Random attachments, point culling and fusion, object merges and removals, keyframe culling:
// the index always equals the links of the live points.
TEST(PointObjectLink, RandomOperationsKeepTheIndexExact) {
  std::mt19937 rng(11);
  Map map;
  std::vector<Keyframe*> keyframes;
  for (int i = 0; i < 12; ++i) keyframes.push_back(map.AddKeyframe(i, 0.1 * i, Features(), Rigid3()));
  std::vector<MapPoint*> points;
  std::uniform_int_distribution<int> op(0, 19), object(-1, 11), keypoint(0, kKeypoints - 1);
  for (int step = 0; step < 3000; ++step) {
    const int o = op(rng);
    const std::vector<Keyframe*> live_keyframes = map.Keyframes();
    const std::vector<MapPoint*> live_points = map.Points();
    auto any_keyframe = [&] { return live_keyframes[std::uniform_int_distribution<size_t>(0, live_keyframes.size() - 1)(rng)]; };
    auto any_point = [&] { return live_points[std::uniform_int_distribution<size_t>(0, live_points.size() - 1)(rng)]; };
    if (o < 6 || live_points.size() < 4) {
      Keyframe* a = any_keyframe();
      Keyframe* b = any_keyframe();
      const int ia = keypoint(rng), ib = keypoint(rng);
      if (a == b || a->points[size_t(ia)] || b->points[size_t(ib)]) continue;
      MapPoint* p = map.AddPoint(Eigen::Vector3d(0, 0, 1), a, 0);
      p->AddObservation(a, ia);
      a->AddPoint(p, ia);
      p->AddObservation(b, ib);
      b->AddPoint(p, ib);
      points.push_back(p);
    } else if (o < 12) {
      map.SetPointObject(any_point(), object(rng));
    } else if (o < 14) {
      map.ErasePoint(any_point());
    } else if (o < 16) {
      map.ReplacePoint(any_point(), any_point());
    } else if (o < 18) {
      map.MergeObjects(object(rng), object(rng));
    } else if (o < 19) {
      map.RemoveObject(object(rng));
    } else if (live_keyframes.size() > 4) {
      map.EraseKeyframe(any_keyframe());
    }
    if (step % 100 == 99) ExpectLinksConsistent(map, points, "random operations");
  }
  ExpectLinksConsistent(map, points, "end of random operations");
}

}  // namespace
}  // namespace voom
