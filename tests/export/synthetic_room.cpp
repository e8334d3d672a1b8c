#include "export/synthetic_room.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace voom::test {

namespace fs = std::filesystem;

bool SyntheticRoom::InsideRoom(const Eigen::Vector3d& p) const {
  return (p.array() > room_min.array()).all() && (p.array() < room_max.array()).all();
}

bool SyntheticRoom::Raycast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d* hit,
                            bool* on_object) const {
  // Room: the ray starts inside, so it leaves through the nearest exit plane.
  double t_room = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (d[i] > 0) t_room = std::min(t_room, (room_max[i] - o[i]) / d[i]);
    if (d[i] < 0) t_room = std::min(t_room, (room_min[i] - o[i]) / d[i]);
  }
  // Ellipsoid: |S^-1 R^T (o + t d - c)| = 1, a quadratic in t.
  const Eigen::Matrix3d r_t = ellipsoid_rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d inv_axes = ellipsoid_axes.cwiseInverse();
  const Eigen::Vector3d oo = (r_t * (o - ellipsoid_center)).cwiseProduct(inv_axes);
  const Eigen::Vector3d dd = (r_t * d).cwiseProduct(inv_axes);
  const double a = dd.squaredNorm(), b = 2 * oo.dot(dd), c = oo.squaredNorm() - 1;
  const double disc = b * b - 4 * a * c;
  double t_obj = std::numeric_limits<double>::infinity();
  if (disc >= 0) {
    const double t0 = (-b - std::sqrt(disc)) / (2 * a);
    if (t0 > 1e-9) t_obj = t0;
  }
  if (!std::isfinite(t_room) && !std::isfinite(t_obj)) return false;
  *on_object = t_obj < t_room;
  *hit = o + std::min(t_obj, t_room) * d;
  return true;
}

std::array<uint8_t, 3> SyntheticRoom::ColorAt(const Eigen::Vector3d& p, bool on_object) const {
  // Base colours have R != B everywhere, so a BGR/RGB swap changes every colour.
  Eigen::Vector3d base;
  if (on_object) {
    base = {230, 50, 30};
  } else {
    // Which wall: the coordinate closest to a room bound.
    int axis = 0;
    bool at_max = false;
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
      if (std::abs(p[i] - room_min[i]) < best) best = std::abs(p[i] - room_min[i]), axis = i, at_max = false;
      if (std::abs(p[i] - room_max[i]) < best) best = std::abs(p[i] - room_max[i]), axis = i, at_max = true;
    }
    static const Eigen::Vector3d kWall[6] = {{40, 150, 220}, {210, 180, 60}, {90, 200, 120},
                                             {200, 90, 160}, {60, 80, 200},  {220, 120, 50}};
    base = kWall[2 * axis + (at_max ? 1 : 0)];
  }
  const Eigen::Vector3i cell = (p / 0.2).array().floor().cast<int>();
  const bool dark = ((cell.x() + cell.y() + cell.z()) & 1) != 0;
  const Eigen::Vector3d rgb = dark ? Eigen::Vector3d(0.55 * base) : base;
  return {uint8_t(rgb.x()), uint8_t(rgb.y()), uint8_t(rgb.z())};
}

double SyntheticRoom::DistanceToEllipsoid(const Eigen::Vector3d& point) const {
  // Closest point x_i = e_i^2 p_i / (t + e_i^2) with sum (e_i p_i / (t + e_i^2))^2 = 1,
  // a function of t decreasing on (-e_min^2, inf): bisection on t.
  const Eigen::Vector3d p = ellipsoid_rotation.toRotationMatrix().transpose() * (point - ellipsoid_center);
  const Eigen::Vector3d e = ellipsoid_axes;
  const Eigen::Vector3d e2 = e.cwiseProduct(e);
  const auto f = [&](double t) {
    double s = 0;
    for (int i = 0; i < 3; ++i) s += std::pow(e[i] * p[i] / (t + e2[i]), 2);
    return s - 1;
  };
  double lo = -e2.minCoeff() + 1e-15, hi = e.maxCoeff() * p.norm() + 1;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) > 0 ? lo : hi) = mid;
  }
  const double t = 0.5 * (lo + hi);
  Eigen::Vector3d x;
  for (int i = 0; i < 3; ++i) x[i] = e2[i] * p[i] / (t + e2[i]);
  // Guard for the degenerate inside case (p on a symmetry plane): the radial projection
  // is an upper bound of the distance.
  const double radial = (p - p / p.cwiseProduct(e.cwiseInverse()).norm()).norm();
  return std::min((p - x).norm(), radial);
}

double SyntheticRoom::DistanceToSurface(const Eigen::Vector3d& p) const {
  double wall;
  if (InsideRoom(p)) {
    wall = std::min((p - room_min).minCoeff(), (room_max - p).minCoeff());
  } else {
    wall = (room_min - p).cwiseMax(p - room_max).cwiseMax(0.0).norm();
  }
  return std::min(wall, DistanceToEllipsoid(p));
}

PinholeCamera SyntheticCamera(int width, int height) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = 0.8125 * width;
  camera.fy = 0.8125 * width;
  camera.cx = 0.5 * width - 0.3;
  camera.cy = 0.5 * height + 0.7;
  // Mild Kinect-like distortion: a back-projection that ignored it would bend the
  // walls by centimetres at the image corners.
  camera.k1 = 0.12;
  camera.k2 = -0.2;
  camera.p1 = 0.002;
  camera.p2 = -0.0015;
  return camera;
}

std::vector<Rigid3> SyntheticKeyframePoses(int count) {
  std::vector<Rigid3> poses;
  const Eigen::Vector3d target(0.2, 0.25, 0.6);
  for (int i = 0; i < count; ++i) {
    const double s = count > 1 ? double(i) / (count - 1) : 0.5;
    const Eigen::Vector3d eye(-0.6 + 1.0 * s, -0.3 + 0.15 * s, -0.9 + 0.2 * std::sin(3 * s));
    // Camera z looks at the target, x right, y down (room y grows "down" too).
    const Eigen::Vector3d z = (target - eye).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d world_from_cam_rotation;
    world_from_cam_rotation << x, y, z;
    poses.emplace_back(world_from_cam_rotation, eye);
  }
  return poses;
}

MapData BuildSyntheticMap(const SyntheticRoom& room, const PinholeCamera& camera,
                          const std::vector<Rigid3>& poses, const std::string& sequence_dir,
                          std::vector<SyntheticFrame>* frames) {
  fs::create_directories(fs::path(sequence_dir) / "rgb");
  fs::create_directories(fs::path(sequence_dir) / "depth");
  MapData map;
  map.camera = camera;
  map.depth_map_factor = 5000;
  map.sequence_dir = sequence_dir;
  std::ofstream rgb_txt(fs::path(sequence_dir) / "rgb.txt"), depth_txt(fs::path(sequence_dir) / "depth.txt"),
      assoc_txt(fs::path(sequence_dir) / "associations.txt");
  rgb_txt << "# color images\n";
  depth_txt << "# depth maps\n";
  std::mt19937 rng(7);
  for (size_t k = 0; k < poses.size(); ++k) {
    const Rigid3& world_from_cam = poses[k];
    const Eigen::Matrix3d rotation = world_from_cam.RotationMatrix();
    cv::Mat color(camera.height, camera.width, CV_8UC3), depth(camera.height, camera.width, CV_16UC1);
    SyntheticFrame frame;
    frame.world_from_cam = world_from_cam;
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const Eigen::Vector3d ray_cam = camera.UnprojectDistorted({double(u), double(v)}, 1.0);
        Eigen::Vector3d hit;
        bool on_object = false;
        if (!room.Raycast(world_from_cam.translation(), rotation * ray_cam, &hit, &on_object)) {
          depth.at<uint16_t>(v, u) = 0;
          color.at<cv::Vec3b>(v, u) = {0, 0, 0};
          continue;
        }
        const double z = (world_from_cam.Inverse() * hit).z();
        depth.at<uint16_t>(v, u) = uint16_t(std::lround(z * 5000));
        const auto rgb = room.ColorAt(hit, on_object);
        color.at<cv::Vec3b>(v, u) = {rgb[2], rgb[1], rgb[0]};  // OpenCV writes BGR
        if (u % 4 == 0 && v % 4 == 0) frame.surface_points.push_back(hit);
      }
    }
    const double t = 1000.0 + 0.1 * double(k);
    char name[64];
    std::snprintf(name, sizeof(name), "%.6f.png", t);
    cv::imwrite((fs::path(sequence_dir) / "rgb" / name).string(), color);
    cv::imwrite((fs::path(sequence_dir) / "depth" / name).string(), depth);
    rgb_txt << std::fixed << t << " rgb/" << name << "\n";
    depth_txt << std::fixed << t << " depth/" << name << "\n";
    assoc_txt << std::fixed << t << " rgb/" << name << " " << t << " depth/" << name << "\n";

    KeyframeData keyframe;
    keyframe.id = int64_t(10 + k);
    keyframe.timestamp = t;
    keyframe.world_from_cam = world_from_cam;
    keyframe.rgb_path = std::string("rgb/") + name;
    keyframe.depth_path = std::string("depth/") + name;
    map.keyframes.push_back(keyframe);

    // Map points: a random subset of the rendered surface, coloured as the scene.
    std::uniform_int_distribution<size_t> pick(0, frame.surface_points.size() - 1);
    for (int i = 0; i < 60; ++i) {
      MapPointData point;
      point.id = int64_t(map.points.size());
      point.position = frame.surface_points[pick(rng)];
      bool on_object = room.DistanceToEllipsoid(point.position) < 1e-6;
      point.color = room.ColorAt(point.position, on_object);
      map.points.push_back(point);
    }
    if (frames) frames->push_back(std::move(frame));
  }
  ObjectData cup;
  cup.id = 0;
  cup.category = 41;  // cup
  cup.center = room.ellipsoid_center;
  cup.axes = room.ellipsoid_axes;
  cup.rotation = room.ellipsoid_rotation;
  map.objects.push_back(cup);
  ObjectData phone;  // floats in free space, nothing observed there
  phone.id = 5;
  phone.category = 67;  // cell phone: a name with a space
  phone.center = Eigen::Vector3d(-0.6, 0.0, 0.9);
  phone.axes = Eigen::Vector3d(0.04, 0.08, 0.01);
  phone.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 3).normalized()));
  map.objects.push_back(phone);
  return map;
}

}  // namespace voom::test
