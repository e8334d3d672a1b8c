// Scene geometry: analytic intersections, distances to surfaces, the default desk layout.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "voom/synth/scene.h"

namespace voom::synth {
namespace {

Eigen::Vector3d RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

TEST(SynthIntersect, EllipsoidHitLiesOnSurfaceAndIsNearest) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.05, 0.5);
  int hits = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d axes(u(rng), u(rng), u(rng));
    const Eigen::Vector3d origin = RandomUnit(rng) * 1.5;
    // Aim near the centre so about half the rays hit.
    const Eigen::Vector3d dir = (-origin + 0.4 * RandomUnit(rng)).normalized();
    Eigen::Vector3d normal;
    const double s = IntersectEllipsoidLocal(origin, dir, axes, 1e-9, &normal);
    // March along the ray: the first sample inside the ellipsoid bounds the hit.
    double first_inside = -1;
    for (double t = 0; t < 3.0; t += 1e-4) {
      const Eigen::Vector3d p = origin + t * dir;
      if (p.cwiseQuotient(axes).squaredNorm() <= 1.0) {
        first_inside = t;
        break;
      }
    }
    if (first_inside < 0) {
      EXPECT_LT(s, 0) << "reported a hit where the ray misses";
      continue;
    }
    ++hits;
    ASSERT_GT(s, 0);
    EXPECT_NEAR(s, first_inside, 2e-4);
    const Eigen::Vector3d p = origin + s * dir;
    EXPECT_NEAR(p.cwiseQuotient(axes).squaredNorm(), 1.0, 1e-9);
    // Normal is the gradient direction of x^T A^-1 x, pointing outwards and against the ray.
    EXPECT_LT(normal.dot(dir), 0);
  }
  EXPECT_GT(hits, 100);
}

TEST(SynthIntersect, BoxHitMatchesMarching) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.05, 0.5);
  int hits = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d half(u(rng), u(rng), u(rng));
    const Eigen::Vector3d origin = RandomUnit(rng) * 1.5;
    const Eigen::Vector3d dir = (-origin + 0.4 * RandomUnit(rng)).normalized();
    Eigen::Vector3d normal;
    const double s = IntersectBoxLocal(origin, dir, half, 1e-9, &normal);
    double first_inside = -1;
    for (double t = 0; t < 3.0; t += 1e-4) {
      const Eigen::Vector3d p = origin + t * dir;
      if ((p.cwiseAbs().array() <= half.array()).all()) {
        first_inside = t;
        break;
      }
    }
    if (first_inside < 0) {
      EXPECT_LT(s, 0);
      continue;
    }
    ++hits;
    ASSERT_GT(s, 0);
    EXPECT_NEAR(s, first_inside, 2e-4);
    const Eigen::Vector3d p = origin + s * dir;
    EXPECT_NEAR(DistanceToBoxSurface(p, half), 0.0, 1e-9);
    // The normal is the face's outward axis: one unit component, facing the ray.
    EXPECT_NEAR(normal.cwiseAbs().sum(), 1.0, 1e-12);
    EXPECT_LT(normal.dot(dir), 0);
  }
  EXPECT_GT(hits, 100);
}

TEST(SynthIntersect, PlaneAndDegenerateRays) {
  Eigen::Vector3d normal;
  EXPECT_NEAR(IntersectPlaneLocal({0, 0, 2}, {0, 0, -1}, 1e-9, &normal), 2.0, 1e-15);
  EXPECT_LT(IntersectPlaneLocal({0, 0, 2}, {0, 0, 1}, 1e-9, &normal), 0);  // pointing away
  EXPECT_LT(IntersectPlaneLocal({0, 0, 2}, {1, 0, 0}, 1e-9, &normal), 0);  // parallel
  // Axis-parallel ray outside a slab never hits; inside it does.
  EXPECT_LT(IntersectBoxLocal({0, 2, 5}, {0, 0, -1}, {1, 1, 1}, 1e-9, &normal), 0);
  EXPECT_NEAR(IntersectBoxLocal({0, 0.5, 5}, {0, 0, -1}, {1, 1, 1}, 1e-9, &normal), 4.0, 1e-12);
  EXPECT_EQ(normal, Eigen::Vector3d(0, 0, 1));
  // Tangent ray grazes a unit sphere at distance 1.
  EXPECT_NEAR(IntersectEllipsoidLocal({-2, 1, 0}, {1, 0, 0}, {1, 1, 1}, 1e-9, &normal), 2.0, 1e-6);
}

TEST(SynthDistance, BoxIsExact) {
  const Eigen::Vector3d half(0.3, 0.2, 0.1);
  EXPECT_NEAR(DistanceToBoxSurface({0, 0, 0}, half), 0.1, 1e-15);    // inside: nearest face
  EXPECT_NEAR(DistanceToBoxSurface({0.5, 0, 0}, half), 0.2, 1e-15);  // facing a face
  EXPECT_NEAR(DistanceToBoxSurface({0.6, 0.6, 0}, half), std::hypot(0.3, 0.4), 1e-15);  // edge
  EXPECT_NEAR(DistanceToBoxSurface({0.3, 0.1, 0.05}, half), 0.0, 1e-15);
}

TEST(SynthDistance, EllipsoidMatchesDenseSurfaceSampling) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.05, 0.4);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d axes(u(rng), u(rng), u(rng));
    const Eigen::Vector3d p = RandomUnit(rng) * std::uniform_real_distribution<double>(0.0, 0.8)(rng);
    const double d = DistanceToEllipsoidSurface(p, axes);
    // Brute force over a fine parametric grid of the surface.
    double brute = 1e9;
    const int n = 300;
    for (int i = 0; i <= n; ++i) {
      const double theta = M_PI * i / n;
      for (int j = 0; j < 2 * n; ++j) {
        const double phi = M_PI * j / n;
        const Eigen::Vector3d q(axes.x() * std::sin(theta) * std::cos(phi),
                                axes.y() * std::sin(theta) * std::sin(phi), axes.z() * std::cos(theta));
        brute = std::min(brute, (q - p).norm());
      }
    }
    // The grid spacing bounds how far the brute-force minimum can be above the truth.
    EXPECT_LE(d, brute + 1e-9) << "trial " << trial;
    EXPECT_GE(d, brute - 0.4 * M_PI / n * 1.5) << "trial " << trial;
  }
  // Sphere: |r - |p||, including the centre and points on the surface.
  EXPECT_NEAR(DistanceToEllipsoidSurface({0, 0, 0}, {0.5, 0.5, 0.5}), 0.5, 1e-9);
  EXPECT_NEAR(DistanceToEllipsoidSurface({0.3, 0.4, 0}, {1, 1, 1}), 0.5, 1e-9);
  EXPECT_NEAR(DistanceToEllipsoidSurface({0, 0, 2}, {1, 1, 1}), 1.0, 1e-9);
  // Centre of an elongated ellipsoid: nearest is the shortest semi-axis.
  EXPECT_NEAR(DistanceToEllipsoidSurface({0, 0, 0}, {0.3, 0.1, 0.2}), 0.1, 1e-9);
}

TEST(SynthScene, DefaultDeskLayout) {
  const SynthScene scene = BuildDefaultScene(1);
  const RoomLayout room;
  ASSERT_GE(scene.objects().size(), 8u);
  std::set<int> categories;
  int boxes = 0, ellipsoids = 0, on_table = 0, elongated = 0;
  for (const auto& object : scene.objects()) {
    categories.insert(object.category);
    (object.shape == Shape::kBox ? boxes : ellipsoids)++;
    const Eigen::Vector3d c = object.world_from_object.translation();
    // Rotations are about the vertical only: local z stays world z, so the bottom of the
    // object is at c.z - axes.z and rests on the table top or the floor.
    const Eigen::Vector3d up = object.world_from_object.rotation() * Eigen::Vector3d::UnitZ();
    EXPECT_NEAR(up.z(), 1.0, 1e-12);
    const double bottom = c.z() - object.axes.z();
    EXPECT_TRUE(std::abs(bottom - room.table_height) < 1e-9 || std::abs(bottom) < 1e-9) << object.id;
    if (std::abs(bottom - room.table_height) < 1e-9) {
      ++on_table;
      // The whole footprint is on the table: extents of the yawed box / ellipse.
      const Eigen::Matrix3d r = object.world_from_object.RotationMatrix();
      const double cs = std::abs(r(0, 0)), sn = std::abs(r(1, 0));
      const double a = object.axes.x(), b = object.axes.y();
      const double ex = object.shape == Shape::kBox ? cs * a + sn * b : std::hypot(cs * a, sn * b);
      const double ey = object.shape == Shape::kBox ? sn * a + cs * b : std::hypot(sn * a, cs * b);
      EXPECT_LT(std::abs(c.x()) + ex, room.table_half_x) << object.id;
      EXPECT_LT(std::abs(c.y()) + ey, room.table_half_y) << object.id;
    }
    const double ratio = object.axes.maxCoeff() / object.axes.minCoeff();
    if (ratio > 2.0) ++elongated;
  }
  EXPECT_GE(categories.size(), 5u);
  EXPECT_GE(boxes, 3);
  EXPECT_GE(ellipsoids, 3);
  EXPECT_GE(on_table, 8);
  EXPECT_GE(elongated, 3);
  // No two objects intersect, for several seeds: points on one object's surface are
  // outside every other.
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    const SynthScene seeded = BuildDefaultScene(seed);
    for (const auto& a : seeded.objects()) {
      for (int k = 0; k < 1000; ++k) {
        Eigen::Vector3d q(unit(rng), unit(rng), unit(rng));
        if (a.shape == Shape::kBox) {
          const int axis = k % 3;
          q[axis] = q[axis] < 0 ? -1 : 1;  // on a face
        } else {
          q.normalize();
        }
        const Eigen::Vector3d p_world = a.world_from_object * q.cwiseProduct(a.axes);
        for (const auto& b : seeded.objects()) {
          if (b.id == a.id) continue;
          const Eigen::Vector3d p = b.world_from_object.Inverse() * p_world;
          const bool inside = b.shape == Shape::kBox ? (p.cwiseAbs().array() < b.axes.array()).all()
                                                     : p.cwiseQuotient(b.axes).squaredNorm() < 1.0;
          ASSERT_FALSE(inside) << "seed " << seed << ": object " << a.id << " intersects object " << b.id;
        }
      }
    }
  }
  // The seed moves and turns objects, but keeps the layout.
  const SynthScene other = BuildDefaultScene(2);
  ASSERT_EQ(other.objects().size(), scene.objects().size());
  double moved = 0;
  for (size_t i = 0; i < scene.objects().size(); ++i) {
    moved = std::max(moved, (other.objects()[i].world_from_object.translation() -
                             scene.objects()[i].world_from_object.translation())
                                .norm());
    EXPECT_EQ(other.objects()[i].category, scene.objects()[i].category);
  }
  EXPECT_GT(moved, 1e-3);
  EXPECT_LT(moved, 0.05);
}

TEST(SynthScene, RaycastHitsLieOnSurfacesAndDistanceIsZeroThere) {
  const SynthScene scene = BuildDefaultScene(5);
  std::mt19937 rng(5);
  const Eigen::Vector3d eye(0.2, -1.6, 1.3);
  int object_hits = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d target(std::uniform_real_distribution<double>(-0.8, 0.8)(rng),
                                 std::uniform_real_distribution<double>(-0.45, 0.45)(rng),
                                 std::uniform_real_distribution<double>(0.6, 1.1)(rng));
    const RayHit hit = scene.Raycast(eye, (target - eye) * 3.0);  // unnormalised on purpose
    ASSERT_TRUE(hit.hit);                                         // the room is closed
    EXPECT_NEAR((hit.point - eye).norm(), hit.distance, 1e-9);
    EXPECT_LT(scene.DistanceToSurface(hit.point), 1e-7);
    EXPECT_NEAR(hit.normal.norm(), 1.0, 1e-9);
    EXPECT_LE(hit.normal.dot(target - eye), 0.0);
    if (hit.object_id > 0) {
      ++object_hits;
      const SceneObject* object = scene.FindObject(hit.object_id);
      ASSERT_NE(object, nullptr);
      EXPECT_EQ(scene.primitives()[hit.primitive].object_id, hit.object_id);
    }
  }
  EXPECT_GT(object_hits, 200);
  // Points off the surfaces.
  EXPECT_NEAR(scene.DistanceToSurface({0, -1.5, 1.9}), 0.8, 1e-9) << "nearest is the ceiling (2.7 m)";
  const Eigen::Vector3d above_table(0.0, -0.35, 0.85);  // 10 cm over the table top, in front of the keyboard
  const double d = scene.DistanceToSurface(above_table);
  EXPECT_GT(d, 0.03);
  EXPECT_LE(d, 0.1 + 1e-9);
}

TEST(SynthScene, ObjectRecordsMatchObjects) {
  const SynthScene scene = BuildDefaultScene(1);
  const auto records = scene.ObjectRecords();
  ASSERT_EQ(records.size(), scene.objects().size());
  for (size_t i = 0; i < records.size(); ++i) {
    const auto& object = scene.objects()[i];
    EXPECT_EQ(records[i].id, object.id);
    EXPECT_EQ(records[i].category, object.category);
    EXPECT_EQ(records[i].shape, object.shape == Shape::kBox ? "box" : "ellipsoid");
    EXPECT_TRUE(records[i].center.isApprox(object.world_from_object.translation()));
    EXPECT_TRUE(records[i].axes.isApprox(object.axes));
    // A point on the object's surface given by the record is on the scene surface.
    const Eigen::Vector3d on_surface =
        records[i].center + records[i].rotation * Eigen::Vector3d(records[i].axes.x(), 0, 0);
    EXPECT_LT(scene.DistanceToSurface(on_surface), 1e-9);
  }
}

}  // namespace
}  // namespace voom::synth
