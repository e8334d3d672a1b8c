// Multi-view refinement and the object map over synthetic RGB-D keyframes.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <random>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "support/test_support.h"
#include "voom/io/object_file.h"
#include "voom/objects/object_map.h"
#include "voom/objects/refinement.h"
#include "voom/objects/wasserstein.h"

namespace voom {
namespace {

PinholeCamera Camera() { return test::Vga525Camera(); }

// Camera at `eye` looking at `target`, world z up (image y down).
Rigid3 LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d forward = (target - eye).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d r;
  r << right, down, forward;
  return Rigid3(r, eye);  // world_from_cam
}

std::vector<double> SortedAxes(const Ellipsoid& e) {
  std::vector<double> a = {e.axes.x(), e.axes.y(), e.axes.z()};
  std::sort(a.begin(), a.end());
  return a;
}

TEST(Refinement, WassersteinResidualNormIsW2) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> pos(0, 600), ax(1, 100), ang(-3, 3);
  for (int i = 0; i < 200; ++i) {
    const Ellipse e1 = Ellipse::FromAxes({pos(rng), pos(rng)}, ax(rng), ax(rng), ang(rng));
    const Ellipse e2 = Ellipse::FromAxes({pos(rng), pos(rng)}, ax(rng), ax(rng), ang(rng));
    double r[6];
    WassersteinResidual<double>(e1.center, e1.Covariance(), e2.center, e2.Covariance(), r);
    double sq = 0;
    for (double v : r) sq += v * v;
    const double w2 = WassersteinSquared(e1, e2);
    EXPECT_NEAR(sq, w2, 1e-8 * (1 + w2));
    WassersteinResidual<double>(e1.center, e1.Covariance(), e1.center, e1.Covariance(), r);
    for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9 * e1.a);
  }
}

struct RefinementCase {
  ObservationModel model;
  const char* name;
};

class RefinementTest : public ::testing::TestWithParam<RefinementCase> {};

TEST_P(RefinementTest, RecoversEllipsoidFromTenNoisyViews) {
  const PinholeCamera cam = Camera();
  Ellipsoid truth;
  truth.center = Eigen::Vector3d(0.3, 2.0, 0.8);
  truth.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) *
                                      Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()));
  truth.axes = Eigen::Vector3d(0.25, 0.12, 0.15);
  std::mt19937 rng(22);
  std::normal_distribution<double> noise(0, 2.0);
  std::vector<RefinementObservation> observations;
  for (int k = 0; k < 10; ++k) {
    // An arc of 100 degrees around the object at 1.2-1.6 m, looking slightly down.
    const double azimuth = -2.4 + 1.75 * k / 9.0;
    const double radius = 1.2 + 0.04 * k;
    const Eigen::Vector3d eye = truth.center + Eigen::Vector3d(radius * std::cos(azimuth), radius * std::sin(azimuth), 0.4);
    const Rigid3 cam_from_world = LookAt(eye, truth.center + Eigen::Vector3d(0.05 * noise(rng), 0, 0)).Inverse();
    const ProjectionResult p = ProjectEllipsoid(truth, cam_from_world, cam);
    ASSERT_TRUE(p.visible());
    // 2 px noise on the outline points, refitted.
    std::vector<Eigen::Vector2d> outline = p.ellipse.SampleBoundary(60);
    for (auto& q : outline) q += Eigen::Vector2d(noise(rng), noise(rng));
    Ellipse observed = *FitEllipse(outline);
    if (GetParam().model == ObservationModel::kM1) observed = Ellipse::InscribedInBox(observed.BoundingBox());
    observations.push_back({cam_from_world, cam, observed});
  }
  // Start: 12 cm off, axes 30% too large / small, rotated 20 degrees.
  Ellipsoid estimate = truth;
  estimate.center += Eigen::Vector3d(0.08, -0.06, 0.06);
  estimate.axes = truth.axes.cwiseProduct(Eigen::Vector3d(1.3, 0.75, 1.25));
  estimate.rotation = truth.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.35, Eigen::Vector3d(1, 1, 0).normalized()));
  RefinementOptions options;
  options.model = GetParam().model;
  const RefinementSummary summary = RefineEllipsoid(observations, &estimate, options);
  ASSERT_TRUE(summary.refined);
  EXPECT_EQ(summary.observations_used, 10);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  const double centre_error = (estimate.center - truth.center).norm();
  EXPECT_LT(centre_error, 0.02) << GetParam().name;
  const std::vector<double> got = SortedAxes(estimate), want = SortedAxes(truth);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(got[i], want[i], 0.1 * want[i]) << GetParam().name << " axis " << i;
  EXPECT_GT(EllipsoidIoU(estimate, truth, 16), 0.75);
  std::cout << "[ refine " << GetParam().name << " ] centre error " << centre_error * 100 << " cm, axes "
            << got[0] << " " << got[1] << " " << got[2] << " (truth " << want[0] << " " << want[1] << " " << want[2]
            << "), " << summary.iterations << " iterations\n";
}

INSTANTIATE_TEST_SUITE_P(Models, RefinementTest,
                         ::testing::Values(RefinementCase{ObservationModel::kM2, "M2"},
                                           RefinementCase{ObservationModel::kM1, "M1"}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Refinement, PriorHoldsTheAxisTheViewsDoNotObserve) {
  // Five views from almost the same direction see the ellipsoid's outline; its extent
  // along the view shows only through perspective, below the outline noise. Starting from
  // a wrong depth axis, the prior on the depth initialisation brings it back; without a
  // prior the noise decides.
  const PinholeCamera cam = Camera();
  Ellipsoid truth;
  truth.center = Eigen::Vector3d(0.0, 2.0, 0.8);
  truth.axes = Eigen::Vector3d(0.25, 0.04, 0.15);  // thin along world y, the viewing direction
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 1.5);
  std::vector<RefinementObservation> observations;
  for (int k = 0; k < 5; ++k) {
    const Eigen::Vector3d eye(-0.02 + 0.01 * k, 0.5, 0.8 + 0.005 * k);
    const Rigid3 cam_from_world = LookAt(eye, truth.center).Inverse();
    const ProjectionResult p = ProjectEllipsoid(truth, cam_from_world, cam);
    ASSERT_TRUE(p.visible());
    // 1.5 px noise on the outline, refitted: more than the perspective effect of the depth axis.
    std::vector<Eigen::Vector2d> outline = p.ellipse.SampleBoundary(60);
    for (auto& q : outline) q += Eigen::Vector2d(noise(rng), noise(rng));
    observations.push_back({cam_from_world, cam, *FitEllipse(outline)});
  }
  Ellipsoid start = truth;
  start.axes.y() = 0.15;  // as thick as it is tall
  Ellipsoid prior = truth;
  prior.axes.y() = 0.05;  // the depth initialisation: about right
  RefinementOptions options;
  Ellipsoid with_prior = start, without_prior = start;
  ASSERT_TRUE(RefineEllipsoid(observations, &with_prior, options, &prior).refined);
  options.log_axes_prior_px = 0;
  options.center_prior_px_per_m = 0;
  RefineEllipsoid(observations, &without_prior, options);
  std::cout << "[ refine prior ] depth semi-axis " << with_prior.axes.y() << " with the prior, "
            << without_prior.axes.y() << " without (truth 0.04, prior 0.05, start 0.15)\n";
  EXPECT_LT(std::abs(with_prior.axes.y() - 0.05), 0.015) << with_prior.axes.transpose();
  EXPECT_LT(std::abs(with_prior.axes.y() - truth.axes.y()), std::abs(without_prior.axes.y() - truth.axes.y()));
  // The observed axes are unaffected by the prior.
  EXPECT_NEAR(with_prior.axes.x(), truth.axes.x(), 0.02);
  EXPECT_NEAR(with_prior.axes.z(), truth.axes.z(), 0.02);
}

TEST(Refinement, TooFewOrInvisibleObservationsLeaveTheEllipsoidUnchanged) {
  const PinholeCamera cam = Camera();
  Ellipsoid e;
  e.center = Eigen::Vector3d(0, 0, 2);
  e.axes = Eigen::Vector3d(0.1, 0.1, 0.1);
  const Ellipsoid before = e;
  std::vector<RefinementObservation> obs = {{Rigid3(), cam, Ellipse::FromAxes({320, 240}, 30, 30, 0)}};
  EXPECT_FALSE(RefineEllipsoid(obs, &e).refined);
  EXPECT_EQ(e.center, before.center);
  // Behind every camera.
  const Rigid3 behind(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -5));
  obs = {{behind, cam, obs[0].observed}, {behind, cam, obs[0].observed}, {behind, cam, obs[0].observed}};
  const RefinementSummary s = RefineEllipsoid(obs, &e);
  EXPECT_FALSE(s.refined);
  EXPECT_EQ(s.observations_used, 0);
  EXPECT_EQ(e.axes, before.axes);
}

// ---------------------------------------------------------------------------------------
// Object map over synthetic keyframes.

struct SceneObject {
  Ellipsoid ellipsoid;
  int category;
};

struct Scene {
  std::vector<SceneObject> objects;
  double wall_y = 3.5;  // a wall at world y = wall_y, facing the cameras
};

Scene MakeScene() {
  Scene s;
  SceneObject cup;
  cup.ellipsoid.center = {-0.35, 2.0, 0.75};
  cup.ellipsoid.axes = {0.06, 0.06, 0.08};
  cup.category = 41;
  SceneObject monitor;
  monitor.ellipsoid.center = {0.1, 2.6, 1.0};
  monitor.ellipsoid.axes = {0.28, 0.06, 0.2};
  monitor.ellipsoid.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.15, Eigen::Vector3d::UnitZ()));
  monitor.category = 62;
  SceneObject bottle;
  bottle.ellipsoid.center = {0.45, 2.1, 0.8};
  bottle.ellipsoid.axes = {0.05, 0.05, 0.12};
  bottle.category = 39;
  s.objects = {cup, monitor, bottle};
  return s;
}

// First positive hit of a world ray with an ellipsoid, or +inf.
double Intersect(const Ellipsoid& e, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
  const Eigen::Matrix3d r_ow = e.rotation.conjugate().toRotationMatrix();
  const Eigen::Vector3d o = (r_ow * (origin - e.center)).cwiseQuotient(e.axes);
  const Eigen::Vector3d d = (r_ow * dir).cwiseQuotient(e.axes);
  const double a = d.squaredNorm(), b = 2 * o.dot(d), c = o.squaredNorm() - 1;
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return std::numeric_limits<double>::infinity();
  const double t = (-b - std::sqrt(disc)) / (2 * a);
  return t > 0 ? t : std::numeric_limits<double>::infinity();
}

cv::Mat RenderDepth(const Scene& scene, const Rigid3& world_from_cam, const PinholeCamera& cam) {
  cv::Mat depth(cam.height, cam.width, CV_32F);
  const Eigen::Matrix3d r = world_from_cam.RotationMatrix();
  const Eigen::Vector3d eye = world_from_cam.translation();
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray_cam((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Eigen::Vector3d dir = r * ray_cam;  // t along dir = camera depth
      double t = dir.y() > 1e-9 ? (scene.wall_y - eye.y()) / dir.y() : 0.0;
      if (!(t > 0)) t = 0;
      for (const auto& o : scene.objects) t = std::min(t > 0 ? t : 1e9, Intersect(o.ellipsoid, eye, dir));
      depth.at<float>(v, u) = float(t < 1e8 ? t : 0.0);
    }
  }
  return depth;
}

// Map points: visible surface samples of each object (tagged with its index) and wall points.
struct TaggedPoint {
  KeyframeMapPoint point;
  int object = -1;  // scene index, -1 = wall
};

std::vector<TaggedPoint> MakeWorldPoints(const Scene& scene) {
  std::vector<TaggedPoint> points;
  int64_t id = 1000;
  for (size_t k = 0; k < scene.objects.size(); ++k) {
    for (const auto& p : scene.objects[k].ellipsoid.SampleSurface(300)) {
      points.push_back({{id++, p, Eigen::Vector2d::Zero()}, int(k)});
    }
  }
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> x(-3.0, 3.0), z(-0.5, 3.0);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(x(rng), scene.wall_y, z(rng));
    points.push_back({{id++, p, Eigen::Vector2d::Zero()}, -1});
  }
  return points;
}

std::vector<KeyframeMapPoint> VisiblePoints(const std::vector<TaggedPoint>& world, const Scene& scene,
                                            const Rigid3& world_from_cam, const PinholeCamera& cam) {
  std::vector<KeyframeMapPoint> visible;
  const Rigid3 cam_from_world = world_from_cam.Inverse();
  const Eigen::Vector3d eye = world_from_cam.translation();
  for (const auto& tp : world) {
    const Eigen::Vector3d pc = cam_from_world * tp.point.position;
    if (pc.z() < 0.1) continue;
    const Eigen::Vector2d px = cam.ProjectUndistorted(pc);
    if (!cam.InImage(px)) continue;
    // Occlusion: no object surface closer along the ray.
    const Eigen::Vector3d dir = tp.point.position - eye;
    const double dist = dir.norm();
    bool occluded = false;
    for (const auto& o : scene.objects) {
      if (Intersect(o.ellipsoid, eye, dir / dist) < dist - 1e-3) occluded = true;
    }
    if (occluded) continue;
    KeyframeMapPoint p = tp.point;
    p.pixel = px;
    visible.push_back(p);
  }
  return visible;
}

ObjectDetection DetectionOf(const Ellipse& e, int category, double score = 0.7) {
  ObjectDetection d;
  d.category = category;
  d.score = score;
  d.ellipse = e;
  d.box = e.BoundingBox();
  d.raw_box = d.box;
  d.box_ellipse = Ellipse::InscribedInBox(d.box);
  return d;
}

Rigid3 KeyframePose(int k) {
  // Walking sideways in front of the table, 1.4-1.7 m from the objects, looking at them.
  const Eigen::Vector3d eye(-0.6 + 0.15 * k, 0.6 + 0.02 * k, 1.2);
  return LookAt(eye, Eigen::Vector3d(0.05, 2.3, 0.85));
}

// The point-object links the caller of ObjectMap keeps (in voom, the live Map): fed to
// AddKeyframe's input and updated from its result, in the documented order.
struct PointLinks {
  std::map<int64_t, int64_t> owner;  // point id -> object id

  void Label(std::vector<KeyframeMapPoint>* points) const {
    for (KeyframeMapPoint& p : *points) {
      auto it = owner.find(p.id);
      p.object_id = it == owner.end() ? -1 : it->second;
    }
  }
  void Apply(const KeyframeObjectsResult& result) {
    for (const auto& [removed, kept] : result.merged) {
      for (auto& [point, object] : owner)
        if (object == removed) object = kept;
    }
    for (int64_t culled : result.culled) {
      for (auto it = owner.begin(); it != owner.end();) it = it->second == culled ? owner.erase(it) : std::next(it);
    }
    for (const auto& [point, object] : result.attached) owner[point] = object;
  }
  std::vector<int64_t> PointsOf(int64_t object) const {
    std::vector<int64_t> out;
    for (const auto& [point, o] : owner)
      if (o == object) out.push_back(point);
    return out;
  }
};

// Keyframe k of the walk (id 10 + k) as a map would give it: the poses of the keyframes
// before it, depth, the visible map points with their links; no detections yet.
KeyframeObjectsInput WalkKeyframe(int k, const Scene& scene, const std::vector<TaggedPoint>& world_points,
                                  const PinholeCamera& cam, const PointLinks& links) {
  const Rigid3 world_from_cam = KeyframePose(k);
  KeyframeObjectsInput input;
  input.keyframe_id = 10 + k;
  input.world_from_cam = world_from_cam;
  for (int j = 0; j < k; ++j) input.keyframe_poses[10 + j] = KeyframePose(j);
  input.camera = cam;
  input.depth = RenderDepth(scene, world_from_cam, cam);
  input.map_points = VisiblePoints(world_points, scene, world_from_cam, cam);
  links.Label(&input.map_points);
  return input;
}

TEST(ObjectMap, BuildsTheSceneFromKeyframes) {
  const PinholeCamera cam = Camera();
  const Scene scene = MakeScene();
  const std::vector<TaggedPoint> world_points = MakeWorldPoints(scene);
  ObjectMapOptions options = ObjectMapOptions::FromConfig(ObjectOptions());  // DA4, M2
  options.world_up = Eigen::Vector3d::UnitZ();
  ObjectMap map(options);
  std::mt19937 rng(32);
  std::normal_distribution<double> noise(0, 1.0);
  std::map<int64_t, int> object_to_scene;
  int64_t false_positive_id = -1;
  bool false_positive_culled = false;
  PointLinks links;
  const int keyframes = 9;
  for (int k = 0; k < keyframes; ++k) {
    const Rigid3 cam_from_world = KeyframePose(k).Inverse();
    KeyframeObjectsInput input = WalkKeyframe(k, scene, world_points, cam, links);
    std::vector<int> det_scene;
    for (size_t s = 0; s < scene.objects.size(); ++s) {
      const ProjectionResult p = ProjectEllipsoid(scene.objects[s].ellipsoid, cam_from_world, cam);
      ASSERT_TRUE(p.visible()) << "keyframe " << k << " object " << s;
      Ellipse e = p.ellipse;
      e.center += Eigen::Vector2d(noise(rng), noise(rng));
      // The monitor is labelled laptop (63) in a third of the keyframes.
      const int category = (s == 1 && k % 3 == 1) ? 63 : scene.objects[s].category;
      input.detections.push_back(DetectionOf(e, category));
      det_scene.push_back(int(s));
    }
    if (k == 2) {
      // A false positive on the wall (enough wall points inside it), never seen again.
      const ObjectDetection fp = DetectionOf(Ellipse::FromAxes({560, 80}, 40, 30, 0), 73, 0.3);
      input.detections.push_back(fp);
      det_scene.push_back(-1);
    }
    input.associations = map.Associate(cam_from_world, cam, input.detections);
    if (k > 0) {
      for (size_t i = 0; i < det_scene.size(); ++i) {
        if (det_scene[i] >= 0) {
          EXPECT_GE(input.associations[i], 0) << "keyframe " << k << " detection " << i;
          if (input.associations[i] >= 0) {
            EXPECT_EQ(object_to_scene[input.associations[i]], det_scene[i]);
          }
        } else {
          EXPECT_EQ(input.associations[i], -1);
        }
      }
    }
    const KeyframeObjectsResult result = map.AddKeyframe(input);
    links.Apply(result);
    ASSERT_EQ(result.detection_objects.size(), input.detections.size());
    if (k == 0) {
      EXPECT_EQ(result.created.size(), 3u);
    }
    for (size_t i = 0; i < det_scene.size(); ++i) {
      const int64_t id = result.detection_objects[i];
      if (det_scene[i] >= 0) {
        ASSERT_GE(id, 0);
        if (k == 0) object_to_scene[id] = det_scene[i];
        EXPECT_EQ(object_to_scene.at(id), det_scene[i]);
      } else if (id >= 0) {
        false_positive_id = id;
      }
    }
    if (k > 0 && k != 2) {
      EXPECT_TRUE(result.created.empty()) << "keyframe " << k;
    }
    EXPECT_TRUE(result.merged.empty());
    for (int64_t c : result.culled) {
      EXPECT_EQ(c, false_positive_id);
      EXPECT_EQ(k, 2 + 5);  // five keyframes after its only observation
      false_positive_culled = true;
    }
  }
  EXPECT_GE(false_positive_id, 0) << "the wall detection should have created an object";
  EXPECT_TRUE(false_positive_culled);
  ASSERT_EQ(map.size(), 3u);
  EXPECT_EQ(map.NumKeyframesAdded(), keyframes);

  for (const Object& object : map.Objects()) {
    const SceneObject& truth = scene.objects[object_to_scene.at(object.id)];
    EXPECT_EQ(object.Category(), truth.category);  // majority vote beats the laptop flips
    EXPECT_EQ(object.NumKeyframes(), keyframes);
    const double centre_error = (object.ellipsoid.center - truth.ellipsoid.center).norm();
    EXPECT_LT(centre_error, 0.03) << "object " << object.id;
    const std::vector<double> got = SortedAxes(object.ellipsoid), want = SortedAxes(truth.ellipsoid);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(got[i], want[i], 0.25 * want[i] + 0.01) << "object " << object.id;
    // Attached map points: mostly the object's own surface points, no wall points.
    int own = 0, other = 0;
    for (int64_t p : links.PointsOf(object.id)) {
      const int tag = world_points[p - 1000].object;
      (tag == object_to_scene.at(object.id) ? own : other)++;
    }
    EXPECT_GT(own, 60) << "object " << object.id;
    EXPECT_LT(other, own / 10 + 1) << "object " << object.id;
    std::cout << "[ object map ] object " << object.id << " (" << truth.category << "): centre error "
              << centre_error * 100 << " cm, " << own << " own points, " << other << " others\n";
  }

  // Every link names a live object (culled objects released theirs).
  for (const auto& [point, object] : links.owner) EXPECT_TRUE(map.Find(object).has_value()) << "point " << point;

  // The map file conversion round-trips (the links are the caller's: none in the data).
  const std::vector<ObjectData> data = map.ToData();
  ObjectMap loaded(options);
  loaded.FromData(data, cam);
  const std::vector<ObjectData> again = loaded.ToData();
  ASSERT_EQ(again.size(), data.size());
  for (size_t i = 0; i < data.size(); ++i) {
    EXPECT_EQ(again[i].id, data[i].id);
    EXPECT_EQ(again[i].category, data[i].category);
    EXPECT_LT((again[i].center - data[i].center).norm(), 1e-12);
    EXPECT_EQ(again[i].observations.size(), data[i].observations.size());
    EXPECT_TRUE(again[i].map_point_ids.empty());
    for (size_t j = 0; j < data[i].observations.size(); ++j) {
      for (int c = 0; c < 5; ++c) EXPECT_NEAR(again[i].observations[j].ellipse[c], data[i].observations[j].ellipse[c], 1e-9);
    }
  }
  // A loaded map can be refined again from the stored observations and the keyframes' poses.
  auto true_poses = [](int64_t id) -> std::optional<Rigid3> { return KeyframePose(int(id - 10)); };
  const Ellipsoid before = loaded.Find(data[0].id)->ellipsoid;
  EXPECT_TRUE(loaded.Refine(data[0].id, true_poses).refined);
  EXPECT_LT((loaded.Find(data[0].id)->ellipsoid.center - before.center).norm(), 0.01);
  // Keyframes the lookup does not know (culled meanwhile) leave their observations out.
  EXPECT_FALSE(loaded.Refine(data[0].id, [](int64_t) { return std::optional<Rigid3>(); }).refined);
  const ObjectRecord record = ToObjectRecord(data[0]);
  EXPECT_EQ(record.shape, "ellipsoid");
  EXPECT_EQ(record.id, data[0].id);
  EXPECT_EQ(record.observations, keyframes);

  // RefineAll with a pose lookup (as after BA): shifting every keyframe shifts the objects.
  const Eigen::Vector3d shift(0.1, 0, 0);
  const int refined = map.RefineAll([&](int64_t id) -> std::optional<Rigid3> {
    EXPECT_EQ(map.size(), 3u);  // the lookup runs without the map's lock held (no deadlock)
    const Rigid3 p = KeyframePose(int(id - 10));
    return Rigid3(p.rotation(), p.translation() + shift);
  });
  EXPECT_EQ(refined, 3);
  for (const Object& object : map.Objects()) {
    const SceneObject& truth = scene.objects[object_to_scene.at(object.id)];
    EXPECT_LT((object.ellipsoid.center - (truth.ellipsoid.center + shift)).norm(), 0.04);
  }
}

// The object map keeps neither keyframe poses nor point links: AddKeyframe refines against
// the poses in its input (as bundle adjustment left them in the map) and takes the points'
// objects from its input (the map's links).
TEST(ObjectMap, PosesAndPointLinksComeFromTheInput) {
  const PinholeCamera cam = Camera();
  const Scene scene = MakeScene();
  const std::vector<TaggedPoint> world_points = MakeWorldPoints(scene);
  ObjectMapOptions options = ObjectMapOptions::FromConfig(ObjectOptions());
  options.world_up = Eigen::Vector3d::UnitZ();
  auto input_for = [&](int k, const PointLinks& links) {
    KeyframeObjectsInput input = WalkKeyframe(k, scene, world_points, cam, links);
    for (const SceneObject& o : scene.objects) {
      input.detections.push_back(DetectionOf(ProjectEllipsoid(o.ellipsoid, KeyframePose(k).Inverse(), cam).ellipse, o.category));
    }
    return input;
  };
  // `unlinked` is fed the same as `map`, but for the links of the last keyframe's points.
  ObjectMap map(options), moved(options), unlinked(options);
  PointLinks links, moved_links, unlinked_links;
  const int keyframes = 6;
  for (int k = 0; k + 1 < keyframes; ++k) {
    for (auto [m, l] : {std::pair{&map, &links}, std::pair{&moved, &moved_links}, std::pair{&unlinked, &unlinked_links}}) {
      KeyframeObjectsInput input = input_for(k, *l);
      input.associations = m->Associate(input.world_from_cam.Inverse(), cam, input.detections);
      l->Apply(m->AddKeyframe(input));
    }
  }
  ASSERT_EQ(map.size(), 3u);
  // The last keyframe: for `moved`, bundle adjustment shifted every keyframe (the new one too)
  // by 10 cm; what the images show is the same.
  const Eigen::Vector3d shift(0.1, 0, 0);
  KeyframeObjectsInput last = input_for(keyframes - 1, links);
  last.associations = map.Associate(last.world_from_cam.Inverse(), cam, last.detections);
  KeyframeObjectsInput shifted = input_for(keyframes - 1, moved_links);
  for (auto& [id, pose] : shifted.keyframe_poses) pose = Rigid3(pose.rotation(), pose.translation() + shift);
  shifted.world_from_cam = Rigid3(shifted.world_from_cam.rotation(), shifted.world_from_cam.translation() + shift);
  for (KeyframeMapPoint& p : shifted.map_points) p.position += shift;
  shifted.associations = moved.Associate(shifted.world_from_cam.Inverse(), cam, shifted.detections);
  const KeyframeObjectsResult r = map.AddKeyframe(last);
  const KeyframeObjectsResult r_moved = moved.AddKeyframe(shifted);
  EXPECT_EQ(r.refined, 3);
  EXPECT_EQ(r_moved.refined, 3);
  for (const Object& a : map.Objects()) {
    const Object b = *moved.Find(a.id);
    const Eigen::Vector3d moved_by = b.ellipsoid.center - a.ellipsoid.center;
    std::cout << "[ object map ] object " << a.id << " refined against poses moved by 10 cm: moved by "
              << moved_by.transpose() * 100 << " cm\n";
    // With the poses (measured: 9.99 cm; the depth initialisation's prior, in the old frame,
    // holds it back by less than 0.2 mm).
    EXPECT_LT((moved_by - shift).norm(), 0.01) << "object " << a.id;
  }
  // The same keyframe with no links in the input: every point inside an object is reported,
  // those already attached to it too; with the links, only new and moved ones.
  KeyframeObjectsInput no_links = input_for(keyframes - 1, PointLinks{});
  no_links.associations = last.associations;
  const KeyframeObjectsResult r_unlinked = unlinked.AddKeyframe(no_links);
  std::map<int64_t, int64_t> linked;  // the links `last` came with
  for (const KeyframeMapPoint& p : last.map_points)
    if (p.object_id >= 0) linked[p.id] = p.object_id;
  size_t kept = 0;
  for (const auto& [point, object] : r_unlinked.attached) {
    auto it = linked.find(point);
    if (it == linked.end() || it->second != object) continue;
    ++kept;  // already attached to this object: not reported with the links
    EXPECT_EQ(std::count(r.attached.begin(), r.attached.end(), std::pair<int64_t, int64_t>(point, object)), 0) << point;
  }
  std::cout << "[ object map ] last keyframe: " << r.attached.size() << " points attached with the links, "
            << r_unlinked.attached.size() << " without (" << kept << " already attached)\n";
  EXPECT_GT(kept, 100u);
  EXPECT_GE(r_unlinked.attached.size(), r.attached.size() + kept);  // more: points that stay with their object
}

TEST(ObjectMap, MergesDuplicatesAndNeedsMapPointsToCreate) {
  const PinholeCamera cam = Camera();
  const Scene scene = MakeScene();
  const std::vector<TaggedPoint> world_points = MakeWorldPoints(scene);
  ObjectMapOptions options;
  options.world_up = Eigen::Vector3d::UnitZ();
  ObjectMap map(options);
  const Rigid3 world_from_cam = KeyframePose(3);
  const Rigid3 cam_from_world = world_from_cam.Inverse();
  KeyframeObjectsInput input;
  input.keyframe_id = 1;
  input.world_from_cam = world_from_cam;
  for (int64_t id = 1; id <= 5; ++id) input.keyframe_poses[id] = world_from_cam;  // all from one viewpoint
  input.camera = cam;
  input.depth = RenderDepth(scene, world_from_cam, cam);
  input.map_points = VisiblePoints(world_points, scene, world_from_cam, cam);
  const Ellipse monitor = ProjectEllipsoid(scene.objects[1].ellipsoid, cam_from_world, cam).ellipse;
  // Two detections of the monitor (a detector's split output), unassociated.
  Ellipse shifted = monitor;
  shifted.center.x() += 6;
  input.detections = {DetectionOf(monitor, 62), DetectionOf(shifted, 63)};
  input.associations = {-1, -1};
  KeyframeObjectsResult r = map.AddKeyframe(input);
  EXPECT_EQ(r.created.size(), 2u);
  ASSERT_EQ(r.merged.size(), 1u);
  EXPECT_EQ(map.size(), 1u);
  EXPECT_EQ(r.detection_objects[0], r.detection_objects[1]);  // both point at the survivor
  EXPECT_EQ(map.Find(r.detection_objects[0])->NumKeyframes(), 1);
  EXPECT_FALSE(r.attached.empty());
  for (const auto& [point, object] : r.attached) EXPECT_EQ(object, r.detection_objects[0]) << "point " << point;

  // No map points inside the detection: no object, even with depth.
  KeyframeObjectsInput empty = input;
  empty.keyframe_id = 2;
  empty.map_points.clear();
  empty.detections = {DetectionOf(ProjectEllipsoid(scene.objects[0].ellipsoid, cam_from_world, cam).ellipse, 41)};
  empty.associations = {-1};
  r = map.AddKeyframe(empty);
  EXPECT_TRUE(r.created.empty());
  EXPECT_EQ(map.size(), 1u);

  // A detection cut by the image border creates no object (its extent is unknown), but
  // once the object exists it is associated and counted, without entering refinement.
  KeyframeObjectsInput truncated = input;
  truncated.keyframe_id = 4;
  truncated.detections = {empty.detections[0]};
  truncated.detections[0].truncated = true;
  truncated.associations = {-1};
  r = map.AddKeyframe(truncated);
  EXPECT_TRUE(r.created.empty());
  EXPECT_EQ(map.size(), 1u);

  // Without depth the map points inside the box initialise the object.
  KeyframeObjectsInput no_depth = input;
  no_depth.keyframe_id = 3;
  no_depth.depth = cv::Mat();
  no_depth.detections = {empty.detections[0]};
  no_depth.associations = {-1};
  r = map.AddKeyframe(no_depth);
  ASSERT_EQ(r.created.size(), 1u);
  EXPECT_LT((map.Find(r.created[0])->ellipsoid.center - scene.objects[0].ellipsoid.center).norm(), 0.06);
  truncated.keyframe_id = 5;
  truncated.associations = {r.created[0]};
  r = map.AddKeyframe(truncated);
  EXPECT_EQ(r.detection_objects[0], truncated.associations[0]);
  const std::optional<Object> cup = map.Find(truncated.associations[0]);
  ASSERT_TRUE(cup.has_value());
  EXPECT_EQ(cup->NumKeyframes(), 2);
  EXPECT_TRUE(cup->observations.back().truncated);

  // Removing the keyframes drops their observations and the emptied objects.
  EXPECT_EQ(map.RemoveKeyframe(1).size(), 1u);
  EXPECT_EQ(map.size(), 1u);
}

TEST(ObjectMap, ObjectsBehindOrBesideTheCameraAreNotAssociated) {
  const PinholeCamera cam = Camera();
  ObjectData cup;
  cup.id = 5;
  cup.category = 41;
  cup.center = Eigen::Vector3d(0, 0, 2);
  cup.axes = Eigen::Vector3d(0.1, 0.1, 0.1);
  ObjectMap map;
  map.FromData({cup}, cam);
  Ellipsoid e;
  e.center = cup.center;
  e.axes = cup.axes;
  const Ellipse seen = ProjectEllipsoid(e, Rigid3(), cam).ellipse;
  const std::vector<ObjectDetection> detections = {DetectionOf(seen, 41)};
  EXPECT_EQ(map.Associate(Rigid3(), cam, detections), (std::vector<int64_t>{5}));
  // Turned around: the object is behind the camera.
  const Rigid3 turned(Eigen::Quaterniond(Eigen::AngleAxisd(3.14159265, Eigen::Vector3d::UnitY())), Eigen::Vector3d::Zero());
  EXPECT_TRUE(map.VisibleObjects(turned, cam).empty());
  EXPECT_EQ(map.Associate(turned, cam, detections), (std::vector<int64_t>{-1}));
  // Camera inside the object.
  const Rigid3 inside(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -2));  // cam_from_world
  EXPECT_TRUE(map.VisibleObjects(inside, cam).empty());
  // Empty inputs.
  EXPECT_TRUE(map.Associate(Rigid3(), cam, {}).empty());
  ObjectMap empty;
  EXPECT_EQ(empty.Associate(Rigid3(), cam, detections), (std::vector<int64_t>{-1}));
}

TEST(ObjectMap, AssociateIsSafeWhileKeyframesAreAdded) {
  const PinholeCamera cam = Camera();
  const Scene scene = MakeScene();
  const std::vector<TaggedPoint> world_points = MakeWorldPoints(scene);
  ObjectMapOptions options;
  options.world_up = Eigen::Vector3d::UnitZ();
  ObjectMap map(options);
  std::atomic<bool> done{false};
  std::atomic<int> calls{0};
  const Rigid3 cam_from_world = KeyframePose(2).Inverse();
  const std::vector<ObjectDetection> detections = {
      DetectionOf(ProjectEllipsoid(scene.objects[2].ellipsoid, cam_from_world, cam).ellipse, 39)};
  std::thread tracker([&] {
    while (!done) {
      const auto ids = map.Associate(cam_from_world, cam, detections);
      EXPECT_EQ(ids.size(), 1u);
      ++calls;
    }
  });
  while (calls.load() == 0) std::this_thread::yield();  // the tracker is running
  for (int k = 0; k < 3; ++k) {
    KeyframeObjectsInput input;
    input.keyframe_id = k;
    input.world_from_cam = KeyframePose(2 * k);
    input.camera = cam;
    input.map_points = VisiblePoints(world_points, scene, input.world_from_cam, cam);
    const Rigid3 cfw = input.world_from_cam.Inverse();
    input.detections = {DetectionOf(ProjectEllipsoid(scene.objects[2].ellipsoid, cfw, cam).ellipse, 39)};
    input.associations = map.Associate(cfw, cam, input.detections);
    map.AddKeyframe(input);
  }
  done = true;
  tracker.join();
  EXPECT_GT(calls.load(), 0);
  EXPECT_EQ(map.size(), 1u);
  EXPECT_EQ(map.Associate(cam_from_world, cam, detections)[0], map.Ids()[0]);
}

}  // namespace
}  // namespace voom
