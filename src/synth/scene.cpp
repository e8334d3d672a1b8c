#include "voom/synth/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "random.h"

namespace voom::synth {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;
}  // namespace

// Plane z = 0: o_z + s d_z = 0  =>  s = -o_z / d_z.
double IntersectPlaneLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double min_s,
                           Eigen::Vector3d* normal_local) {
  if (std::abs(d.z()) < 1e-300) return -1;
  const double s = -o.z() / d.z();
  if (!(s > min_s)) return -1;
  if (normal_local) *normal_local = Eigen::Vector3d::UnitZ();
  return s;
}

// Slab test: the ray is inside the box for s in [max_i s_near_i, min_i s_far_i], with
// s_near/far_i = (-+h_i - o_i) / d_i. The entry slab gives the face normal.
double IntersectBoxLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& half,
                         double min_s, Eigen::Vector3d* normal_local) {
  double s_near = -kInf, s_far = kInf;
  int near_axis = -1, far_axis = -1;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-300) {
      if (std::abs(o[i]) > half[i]) return -1;
      continue;
    }
    const double inv = 1.0 / d[i];
    double s1 = (-half[i] - o[i]) * inv;
    double s2 = (half[i] - o[i]) * inv;
    if (s1 > s2) std::swap(s1, s2);
    if (s1 > s_near) {
      s_near = s1;
      near_axis = i;
    }
    if (s2 < s_far) {
      s_far = s2;
      far_axis = i;
    }
    if (s_near > s_far) return -1;
  }
  double s;
  int axis;
  if (s_near > min_s) {
    s = s_near;
    axis = near_axis;
  } else if (s_far > min_s) {  // origin inside the box: the exit face
    s = s_far;
    axis = far_axis;
  } else {
    return -1;
  }
  if (axis < 0) return -1;
  if (normal_local) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[axis] = (o[axis] + s * d[axis]) >= 0 ? 1.0 : -1.0;
    *normal_local = n;
  }
  return s;
}

// In coordinates scaled by 1/axes the ellipsoid is the unit sphere:
// |o' + s d'|^2 = 1  =>  A s^2 + 2 B s + C = 0, A = d'.d', B = o'.d', C = o'.o' - 1.
// The gradient of x^T diag(1/a^2) x gives the normal x_i / a_i^2.
double IntersectEllipsoidLocal(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                               const Eigen::Vector3d& axes, double min_s, Eigen::Vector3d* normal_local) {
  const Eigen::Vector3d os = o.cwiseQuotient(axes);
  const Eigen::Vector3d ds = d.cwiseQuotient(axes);
  const double a = ds.squaredNorm();
  const double b = os.dot(ds);
  const double c = os.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc < 0 || a <= 0) return -1;
  const double root = std::sqrt(disc);
  // Numerically stable pair of roots: q = -(b + sign(b) root), s = q / a and c / q.
  const double q = -(b + (b >= 0 ? root : -root));
  double s1 = q / a;
  double s2 = q != 0 ? c / q : s1;
  if (s1 > s2) std::swap(s1, s2);
  double s;
  if (s1 > min_s) {
    s = s1;
  } else if (s2 > min_s) {
    s = s2;
  } else {
    return -1;
  }
  if (normal_local) {
    const Eigen::Vector3d p = o + s * d;
    *normal_local = p.cwiseQuotient(axes.cwiseProduct(axes));
  }
  return s;
}

// Outside: length of the positive part of |p| - h. Inside: distance to the nearest face.
double DistanceToBoxSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& half) {
  const Eigen::Vector3d q = p.cwiseAbs() - half;
  if ((q.array() > 0).any()) return q.cwiseMax(0.0).norm();
  return -q.maxCoeff();
}

// Closest point x on x^T diag(1/a^2) x = 1 to y (in the positive octant by symmetry):
// x_i = a_i^2 y_i / (t + a_i^2), where t is the largest root of
//   F(t) = sum_i (a_i y_i / (t + a_i^2))^2 - 1,
// strictly decreasing on t > -m^2 (m the shortest semi-axis; t is the closest point's
// Lagrange multiplier). Bisection runs on u = t + m^2 > 0, which keeps full relative
// precision near the pole at u = 0 (points deep inside). y along the shortest axis is
// nudged off 0 so the pole exists (points on the medial surface then get one of their
// equally near closest points).
double DistanceToEllipsoidSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& axes) {
  Eigen::Vector3d y = p.cwiseAbs();
  int m = 0;
  for (int i = 1; i < 3; ++i)
    if (axes[i] < axes[m]) m = i;
  const double am = axes[m];
  if (y[m] < 1e-12 * am) y[m] = 1e-12 * am;
  Eigen::Vector3d offset;  // a_i^2 - m^2 >= 0
  for (int i = 0; i < 3; ++i) offset[i] = axes[i] * axes[i] - am * am;
  auto f = [&](double u) {
    double sum = 0;
    for (int i = 0; i < 3; ++i) {
      const double r = axes[i] * y[i] / (u + offset[i]);
      sum += r * r;
    }
    return sum - 1.0;
  };
  // F(u_lo) >= 0 from the m term alone; F(u_hi) <= 0 since every denominator >= u_hi.
  double lo = am * y[m];
  double hi = std::max(lo, axes.cwiseProduct(y).norm());
  for (int iter = 0; iter < 400; ++iter) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    if (f(mid) > 0) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  const double u = 0.5 * (lo + hi);
  Eigen::Vector3d x;
  for (int i = 0; i < 3; ++i) x[i] = axes[i] * axes[i] * y[i] / (u + offset[i]);
  return (x - y).norm();
}

int SynthScene::AddPrimitive(Primitive primitive) {
  primitives_.push_back(std::move(primitive));
  return int(primitives_.size()) - 1;
}

int SynthScene::AddObject(int category, Shape shape, const Rigid3& world_from_object,
                          const Eigen::Vector3d& axes, uint32_t texture_seed) {
  SceneObject object;
  object.id = int(objects_.size()) + 1;
  object.category = category;
  object.shape = shape;
  object.world_from_object = world_from_object;
  object.axes = axes;
  Primitive primitive;
  primitive.shape = shape;
  primitive.world_from_local = world_from_object;
  primitive.half_size = axes;
  primitive.object_id = object.id;
  primitive.texture = TextureStyle::kObject;
  primitive.texture_seed = texture_seed;
  primitive.name = "object " + std::to_string(object.id);
  object.primitive = AddPrimitive(primitive);
  objects_.push_back(object);
  return object.id;
}

const SceneObject* SynthScene::FindObject(int id) const {
  for (const auto& object : objects_)
    if (object.id == id) return &object;
  return nullptr;
}

RayHit SynthScene::Raycast(const Eigen::Vector3d& origin_world, const Eigen::Vector3d& dir_world) const {
  RayHit best;
  const double norm = dir_world.norm();
  if (!(norm > 0)) return best;
  const Eigen::Vector3d dir = dir_world / norm;
  double best_s = kInf;
  Eigen::Vector3d best_normal_local = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < primitives_.size(); ++i) {
    const Primitive& prim = primitives_[i];
    const Eigen::Matrix3d local_from_world = prim.world_from_local.RotationMatrix().transpose();
    const Eigen::Vector3d o = local_from_world * (origin_world - prim.world_from_local.translation());
    const Eigen::Vector3d d = local_from_world * dir;
    Eigen::Vector3d normal_local;
    double s = -1;
    switch (prim.shape) {
      case Shape::kPlane:
        s = IntersectPlaneLocal(o, d, 1e-9, &normal_local);
        break;
      case Shape::kBox:
        s = IntersectBoxLocal(o, d, prim.half_size, 1e-9, &normal_local);
        break;
      case Shape::kEllipsoid:
        s = IntersectEllipsoidLocal(o, d, prim.half_size, 1e-9, &normal_local);
        break;
    }
    if (s > 0 && s < best_s) {
      best_s = s;
      best.primitive = int(i);
      best_normal_local = normal_local;
    }
  }
  if (best.primitive < 0) return best;
  const Primitive& prim = primitives_[best.primitive];
  best.hit = true;
  best.distance = best_s;
  best.object_id = prim.object_id;
  best.point = origin_world + best_s * dir;
  Eigen::Vector3d normal = (prim.world_from_local.rotation() * best_normal_local).normalized();
  if (normal.dot(dir) > 0) normal = -normal;
  best.normal = normal;
  return best;
}

double SynthScene::DistanceToSurface(const Eigen::Vector3d& point_world) const {
  double best = kInf;
  // Planes and boxes first: cheap, and they bound the ellipsoid work below.
  for (int pass = 0; pass < 2; ++pass) {
    for (const Primitive& prim : primitives_) {
      const bool ellipsoid = prim.shape == Shape::kEllipsoid;
      if ((pass == 1) != ellipsoid) continue;
      const Eigen::Vector3d p = prim.world_from_local.Inverse() * point_world;
      switch (prim.shape) {
        case Shape::kPlane:
          best = std::min(best, std::abs(p.z()));
          break;
        case Shape::kBox:
          best = std::min(best, DistanceToBoxSurface(p, prim.half_size));
          break;
        case Shape::kEllipsoid: {
          // |p| - max axis <= distance to the surface from outside; skip hopeless ones.
          if (p.norm() - prim.half_size.maxCoeff() >= best) break;
          best = std::min(best, DistanceToEllipsoidSurface(p, prim.half_size));
          break;
        }
      }
    }
  }
  return best;
}

std::vector<ObjectRecord> SynthScene::ObjectRecords() const {
  std::vector<ObjectRecord> records;
  for (const auto& object : objects_) {
    ObjectRecord r;
    r.id = object.id;
    r.category = object.category;
    r.shape = object.shape == Shape::kEllipsoid ? "ellipsoid" : "box";
    r.center = object.world_from_object.translation();
    r.axes = object.axes;
    r.rotation = object.world_from_object.rotation();
    records.push_back(r);
  }
  return records;
}

namespace {

// Local z = normal, local y = `up` projected into the plane (so wall textures stand
// upright), x = y x z.
Rigid3 PlaneFrame(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = normal.normalized();
  const Eigen::Vector3d x = up.cross(z).normalized();
  Eigen::Matrix3d world_from_local;
  world_from_local.col(0) = x;
  world_from_local.col(1) = z.cross(x);
  world_from_local.col(2) = z;
  return Rigid3(world_from_local, point);
}

Rigid3 YawedFrame(double x, double y, double z, double yaw) {
  return Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())),
                Eigen::Vector3d(x, y, z));
}

struct ObjectSpec {
  int category;
  Shape shape;
  double x, y;           // nominal footprint centre on the table / floor
  Eigen::Vector3d axes;  // semi-axes, z vertical
  double yaw_range;      // yaw drawn in [-range, range] (rad) around yaw0
  double yaw0;
  bool on_floor;
};

}  // namespace

SynthScene BuildDefaultScene(uint64_t seed, const RoomLayout& layout) {
  SynthScene scene;
  Rng rng(HashCombine(seed, 0x5ce4e));
  auto texture_seed = [&]() { return uint32_t(rng.Next() >> 32); };

  auto add_plane = [&](const std::string& name, const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                       TextureStyle style) {
    Primitive p;
    p.shape = Shape::kPlane;
    const bool horizontal = std::abs(normal.z()) > 0.5;
    p.world_from_local =
        PlaneFrame(point, normal, horizontal ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ());
    p.texture = style;
    p.texture_seed = texture_seed();
    p.name = name;
    scene.AddPrimitive(p);
  };
  add_plane("floor", {0, 0, 0}, Eigen::Vector3d::UnitZ(), TextureStyle::kFloorTiles);
  add_plane("ceiling", {0, 0, layout.height}, -Eigen::Vector3d::UnitZ(), TextureStyle::kCeiling);
  add_plane("wall -x", {-layout.half_x, 0, 0}, Eigen::Vector3d::UnitX(), TextureStyle::kWallBricks);
  add_plane("wall +x", {layout.half_x, 0, 0}, -Eigen::Vector3d::UnitX(), TextureStyle::kWallBricks);
  add_plane("wall -y", {0, -layout.half_y, 0}, Eigen::Vector3d::UnitY(), TextureStyle::kWallBricks);
  add_plane("wall +y", {0, layout.half_y, 0}, -Eigen::Vector3d::UnitY(), TextureStyle::kWallBricks);

  // Table: top slab and four legs.
  {
    Primitive top;
    top.shape = Shape::kBox;
    top.world_from_local = YawedFrame(0, 0, layout.table_height - 0.5 * layout.table_thickness, 0);
    top.half_size = {layout.table_half_x, layout.table_half_y, 0.5 * layout.table_thickness};
    top.texture = TextureStyle::kWood;
    top.texture_seed = texture_seed();
    top.name = "table top";
    scene.AddPrimitive(top);
    const double leg_half_height = 0.5 * (layout.table_height - layout.table_thickness);
    for (int i = 0; i < 4; ++i) {
      Primitive leg;
      leg.shape = Shape::kBox;
      const double sx = (i & 1) ? 1 : -1, sy = (i & 2) ? 1 : -1;
      leg.world_from_local = YawedFrame(sx * (layout.table_half_x - 0.08), sy * (layout.table_half_y - 0.07),
                                        leg_half_height, 0);
      leg.half_size = {0.025, 0.025, leg_half_height};
      leg.texture = TextureStyle::kWood;
      leg.texture_seed = texture_seed();
      leg.name = "table leg";
      scene.AddPrimitive(leg);
    }
  }

  // A desk scene. Objects with free yaw have footprint circles (half-diagonal / largest
  // semi-axis, plus the 1.5 cm jitter) clear of their neighbours; the tv and keyboard
  // only turn a little (tests check the solids never intersect).
  const double pi = kPi;
  const ObjectSpec specs[] = {
      {62, Shape::kBox, 0.00, 0.30, {0.32, 0.03, 0.21}, 0.17, 0, false},         // tv
      {66, Shape::kBox, 0.00, -0.12, {0.21, 0.07, 0.015}, 0.2, 0, false},        // keyboard
      {64, Shape::kEllipsoid, 0.34, -0.08, {0.05, 0.03, 0.02}, pi, 0, false},    // mouse
      {63, Shape::kBox, -0.48, -0.05, {0.17, 0.12, 0.012}, 0.7, 0, false},       // laptop
      {41, Shape::kEllipsoid, 0.55, 0.05, {0.045, 0.045, 0.055}, pi, 0, false},  // cup
      {41, Shape::kEllipsoid, -0.20, 0.12, {0.04, 0.04, 0.05}, pi, 0, false},    // cup
      {39, Shape::kEllipsoid, 0.62, 0.28, {0.035, 0.035, 0.12}, pi, 0, false},   // bottle
      {73, Shape::kBox, 0.47, -0.29, {0.11, 0.075, 0.02}, pi, 0, false},         // book
      {45, Shape::kEllipsoid, -0.66, -0.33, {0.08, 0.08, 0.035}, pi, 0, false},  // bowl
      {75, Shape::kEllipsoid, 0.42, 0.22, {0.05, 0.05, 0.11}, pi, 0, false},     // vase
      {77, Shape::kEllipsoid, -0.50, 0.28, {0.09, 0.07, 0.12}, pi, 0, false},    // teddy bear
      {56, Shape::kBox, 1.15, -0.30, {0.22, 0.22, 0.45}, 0.3, 0, true},          // chair
  };
  for (const ObjectSpec& spec : specs) {
    const double jx = rng.Uniform(-0.015, 0.015);
    const double jy = rng.Uniform(-0.015, 0.015);
    const double yaw = spec.yaw0 + rng.Uniform(-spec.yaw_range, spec.yaw_range);
    const double base = spec.on_floor ? 0.0 : layout.table_height;
    scene.AddObject(spec.category, spec.shape,
                    YawedFrame(spec.x + jx, spec.y + jy, base + spec.axes.z(), yaw), spec.axes,
                    texture_seed());
  }
  return scene;
}

}  // namespace voom::synth
