// The object covisibility graph kept by Map: keyframe-object observations and keyframe-keyframe
// weights (shared objects), under observation, merging, object removal, keyframe culling, and
// through the map file.
#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "voom/features/frame_features.h"
#include "voom/map/map.h"
#include "voom/map/map_data.h"

namespace voom {
namespace {

// Weights recomputed from scratch from the keyframes' object sets.
std::map<std::pair<int64_t, int64_t>, int> BruteForceWeights(const Map& map) {
  std::map<std::pair<int64_t, int64_t>, int> out;
  const std::vector<Keyframe*> keyframes = map.Keyframes();
  for (size_t a = 0; a < keyframes.size(); ++a) {
    for (size_t b = a + 1; b < keyframes.size(); ++b) {
      int shared = 0;
      for (const auto& [id, count] : keyframes[a]->objects) shared += keyframes[b]->objects.count(id) ? 1 : 0;
      if (shared > 0) out[{keyframes[a]->id, keyframes[b]->id}] = shared;
    }
  }
  return out;
}

// The kept graph: symmetric, no zero or negative weights, no edge to a culled keyframe, every
// object's observer list equal to the keyframes holding it, and the weights of the brute force.
void ExpectConsistent(const Map& map, const char* where) {
  SCOPED_TRACE(where);
  std::map<std::pair<int64_t, int64_t>, int> kept;
  std::set<int64_t> objects;
  for (Keyframe* kf : map.Keyframes()) {
    for (const auto& [other, w] : kf->object_connections) {
      EXPECT_FALSE(other->bad) << "edge " << kf->id << "-" << other->id << " to a culled keyframe";
      EXPECT_GT(w, 0);
      auto back = other->object_connections.find(kf);
      ASSERT_NE(back, other->object_connections.end()) << "edge " << kf->id << "-" << other->id << " one way only";
      EXPECT_EQ(back->second, w);
      if (kf->id < other->id) kept[{kf->id, other->id}] = w;
    }
    for (const auto& [id, count] : kf->objects) {
      EXPECT_GT(count, 0);
      objects.insert(id);
    }
  }
  EXPECT_EQ(kept, BruteForceWeights(map));
  for (int64_t id : objects) {
    std::vector<int64_t> observers, holders;
    for (Keyframe* kf : map.KeyframesObserving(id)) observers.push_back(kf->id);
    for (Keyframe* kf : map.Keyframes())
      if (kf->objects.count(id)) holders.push_back(kf->id);
    EXPECT_EQ(observers, holders) << "object " << id;
  }
}

std::vector<Keyframe*> AddKeyframes(Map& map, int n) {
  std::vector<Keyframe*> out;
  for (int i = 0; i < n; ++i) out.push_back(map.AddKeyframe(i, 0.1 * i, FrameFeatures{}, Rigid3()));
  return out;
}

TEST(ObjectGraph, ObservationsMergesRemovalAndCulling) {
  Map map;
  const std::vector<Keyframe*> kf = AddKeyframes(map, 5);
  // kf0: {1, 2}, kf1: {1}, kf2: {2, 3}, kf3: {3}, kf4: {1, 2, 3}
  map.AddObjectObservation(kf[0], 1);
  map.AddObjectObservation(kf[0], 2);
  map.AddObjectObservation(kf[1], 1);
  map.AddObjectObservation(kf[2], 2);
  map.AddObjectObservation(kf[2], 3);
  map.AddObjectObservation(kf[3], 3);
  for (int id : {1, 2, 3}) map.AddObjectObservation(kf[4], id);
  map.AddObjectObservation(kf[0], 1);  // a second detection of object 1: a count, not an edge
  ExpectConsistent(map, "after observations");
  EXPECT_EQ(kf[0]->objects.at(1), 2);
  EXPECT_EQ(kf[4]->object_connections.at(kf[0]), 2);
  EXPECT_EQ(kf[4]->object_connections.at(kf[2]), 2);
  EXPECT_EQ(kf[0]->object_connections.count(kf[3]), 0u);
  const std::vector<Keyframe*> best = map.ObjectCovisibles(kf[4]);
  ASSERT_EQ(best.size(), 4u);
  EXPECT_EQ(best[0], kf[0]);  // 2 shared, older than kf2
  EXPECT_EQ(best[1], kf[2]);

  map.MergeObjects(3, 2);  // kf2 holds both: counts add up, no self-edge, one shared object
  ExpectConsistent(map, "after merging 3 into 2");
  EXPECT_EQ(kf[2]->objects.at(2), 2);
  EXPECT_EQ(kf[2]->objects.count(3), 0u);
  EXPECT_EQ(kf[3]->object_connections.at(kf[0]), 1);  // now through object 2
  EXPECT_TRUE(map.KeyframesObserving(3).empty());

  map.RemoveObject(1);
  ExpectConsistent(map, "after removing object 1");
  EXPECT_TRUE(kf[1]->object_connections.empty());
  EXPECT_EQ(kf[4]->object_connections.at(kf[0]), 1);

  map.EraseKeyframe(kf[2]);
  ExpectConsistent(map, "after culling keyframe 2");
  EXPECT_TRUE(kf[2]->objects.empty());
  EXPECT_TRUE(kf[2]->object_connections.empty());
  for (Keyframe* k : map.Keyframes()) EXPECT_EQ(k->object_connections.count(kf[2]), 0u);

  const MapData data = map.ToData();
  std::map<std::pair<int64_t, int64_t>, int> exported;
  for (const CovisibilityEdgeData& e : data.object_covisibility) {
    EXPECT_LT(e.keyframe_a, e.keyframe_b);
    exported[{e.keyframe_a, e.keyframe_b}] = e.weight;
  }
  EXPECT_EQ(exported, BruteForceWeights(map));
}

// Random observations, merges, removals and cullings: the kept graph always equals the graph
// recomputed from scratch; the map file carries it exactly.
TEST(ObjectGraph, RandomOperationsKeepTheGraphExact) {
  std::mt19937 rng(7);
  Map map;
  std::vector<Keyframe*> keyframes = AddKeyframes(map, 40);
  std::uniform_int_distribution<int> object(0, 14), op(0, 19);
  for (int step = 0; step < 600; ++step) {
    const int o = op(rng);
    std::vector<Keyframe*> live = map.Keyframes();
    Keyframe* kf = live[std::uniform_int_distribution<size_t>(0, live.size() - 1)(rng)];
    if (o < 15) {
      map.AddObjectObservation(kf, object(rng));
    } else if (o < 17) {
      map.MergeObjects(object(rng), object(rng));
    } else if (o < 18) {
      map.RemoveObject(object(rng));
    } else if (live.size() > 5) {
      map.EraseKeyframe(kf);
    }
    if (step % 50 == 49) ExpectConsistent(map, "random operations");
  }
  ExpectConsistent(map, "end of random operations");
  MapData data = map.ToData();
  ASSERT_FALSE(data.object_covisibility.empty());
  // A saved map carries its camera (checked on load), as System::ExportMap sets it.
  data.camera.fx = data.camera.fy = 525;
  data.camera.cx = 319.5;
  data.camera.cy = 239.5;
  data.camera.width = 640;
  data.camera.height = 480;
  const std::filesystem::path path = std::filesystem::temp_directory_path() / "voom_object_graph_test.voom";
  SaveMapFile(path.string(), data);
  const MapData loaded = LoadMapFile(path.string());
  std::filesystem::remove(path);
  auto as_tuples = [](const std::vector<CovisibilityEdgeData>& edges) {
    std::vector<std::tuple<int64_t, int64_t, int>> out;
    for (const auto& e : edges) out.emplace_back(e.keyframe_a, e.keyframe_b, e.weight);
    std::sort(out.begin(), out.end());
    return out;
  };
  EXPECT_EQ(as_tuples(loaded.object_covisibility), as_tuples(data.object_covisibility));
  std::map<std::pair<int64_t, int64_t>, int> exported;
  for (const auto& e : loaded.object_covisibility) exported[{e.keyframe_a, e.keyframe_b}] = e.weight;
  EXPECT_EQ(exported, BruteForceWeights(map));
}

}  // namespace
}  // namespace voom
