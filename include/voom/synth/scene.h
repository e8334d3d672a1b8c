#pragma once
// Synthetic scene: a closed room (floor, four walls, ceiling), a table and object
// instances, all analytic primitives (infinite planes, oriented boxes, ellipsoids).
// World frame: metres, z up, floor at z = 0, table centred over the origin.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/rigid3.h"
#include "voom/io/object_file.h"

namespace voom::synth {

enum class Shape { kPlane, kBox, kEllipsoid };

// Texture families; each primitive also has its own texture seed.
enum class TextureStyle { kFloorTiles, kWallBricks, kCeiling, kWood, kObject };

struct Primitive {
  Shape shape = Shape::kPlane;
  // Plane: local z is the normal (pointing into the room), the origin lies on the plane.
  // Box: centred at the local origin, faces along the local axes.
  // Ellipsoid: centred at the local origin, semi-axes along the local axes.
  Rigid3 world_from_local;
  Eigen::Vector3d half_size = Eigen::Vector3d::Zero();  // box half-extents / ellipsoid semi-axes
  int object_id = 0;                                    // > 0 for object instances, 0 otherwise
  TextureStyle texture = TextureStyle::kObject;
  uint32_t texture_seed = 0;
  std::string name;
};

struct SceneObject {
  int id = 0;        // >= 1, also the value in the instance mask
  int category = 0;  // COCO index 0..79
  Shape shape = Shape::kBox;
  Rigid3 world_from_object;
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();  // semi-axes / half-extents, metres
  int primitive = -1;                              // index into SynthScene::primitives()
};

struct RayHit {
  bool hit = false;
  double distance = 0;  // along the unit ray direction, metres
  int primitive = -1;
  int object_id = 0;                                 // 0 = not an object (room, table)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // world
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // world, unit, facing the ray origin
};

class SynthScene {
 public:
  // Adds a primitive; returns its index.
  int AddPrimitive(Primitive primitive);
  // Adds an object instance (box or ellipsoid) and its primitive; returns the object id.
  int AddObject(int category, Shape shape, const Rigid3& world_from_object, const Eigen::Vector3d& axes,
                uint32_t texture_seed);

  const std::vector<Primitive>& primitives() const { return primitives_; }
  const std::vector<SceneObject>& objects() const { return objects_; }
  const SceneObject* FindObject(int id) const;

  // Nearest intersection of the ray origin + s * dir (s > 1e-9) with any primitive.
  // `dir` need not be unit length; RayHit::distance is measured in metres.
  RayHit Raycast(const Eigen::Vector3d& origin_world, const Eigen::Vector3d& dir_world) const;

  // Unsigned distance (metres) from a world point to the nearest primitive surface.
  // Exact for planes and boxes; for ellipsoids the closest point is found by bisection
  // on the Lagrange parameter (exact up to ~1e-9 m).
  double DistanceToSurface(const Eigen::Vector3d& point_world) const;

  // Ground-truth object records for objects_gt.json.
  std::vector<ObjectRecord> ObjectRecords() const;

 private:
  std::vector<Primitive> primitives_;
  std::vector<SceneObject> objects_;
};

// Ray / primitive intersections in the primitive's local frame: origin o, direction d
// (any length); return the smallest s > min_s with o + s d on the surface, or a negative
// value for no hit. The local normal (not normalised) is written to `normal_local`.
double IntersectPlaneLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double min_s,
                           Eigen::Vector3d* normal_local);
double IntersectBoxLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& half,
                         double min_s, Eigen::Vector3d* normal_local);
double IntersectEllipsoidLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                               const Eigen::Vector3d& axes, double min_s, Eigen::Vector3d* normal_local);

// Unsigned distances to primitive surfaces, point in the local frame.
double DistanceToBoxSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& half);
double DistanceToEllipsoidSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& axes);

// Room and table dimensions of the default scene.
struct RoomLayout {
  double half_x = 3.0, half_y = 3.0, height = 2.7;  // room interior
  double table_half_x = 0.8, table_half_y = 0.45;   // table top footprint
  double table_height = 0.75;                       // top surface height
  double table_thickness = 0.04;
};

// The default desk scene: room, table with legs, a chair and >= 10 objects of >= 8 COCO
// categories (cups, bottle, book, keyboard, laptop, tv, mouse, bowl, vase, teddy bear,
// chair), boxes and ellipsoids with random yaw; the seed moves objects by a few
// centimetres, turns them about the vertical and picks the texture seeds.
SynthScene BuildDefaultScene(uint64_t seed, const RoomLayout& layout = RoomLayout());

}  // namespace voom::synth
