#pragma once
// A small synthetic RGB-D scene for the export tests, rendered by exact ray casting:
// the inside of a box room with a textured checkerboard on every wall and a rotated,
// red-ish ellipsoid object. Frames are written in TUM layout (16-bit depth, factor
// 5000) with a distorted camera, and a MapData with ground-truth keyframe poses, map
// points on the surfaces and two objects (the rendered ellipsoid and one floating in
// free space) is built around them.
#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/map/map_data.h"

namespace voom::test {

struct SyntheticRoom {
  Eigen::Vector3d room_min{-1.5, -1.0, -1.5}, room_max{1.5, 1.2, 1.5};
  Eigen::Vector3d ellipsoid_center{0.25, 0.35, 0.55};
  Eigen::Vector3d ellipsoid_axes{0.28, 0.16, 0.2};
  Eigen::Quaterniond ellipsoid_rotation{Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.3, 1, 0.2).normalized())};

  // Camera-frame ray (any length) -> hit; false when nothing is hit.
  bool Raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Eigen::Vector3d* hit,
               bool* on_object) const;
  // Colour (RGB) of a surface point: a 0.2 m checkerboard over a per-surface base colour.
  std::array<uint8_t, 3> ColorAt(const Eigen::Vector3d& point, bool on_object) const;
  // Exact unsigned distance to the nearest scene surface (walls or ellipsoid).
  double DistanceToSurface(const Eigen::Vector3d& point) const;
  double DistanceToEllipsoid(const Eigen::Vector3d& point) const;
  bool InsideRoom(const Eigen::Vector3d& point) const;
};

// The distorted test camera (width x height, ~63 degree horizontal field of view).
PinholeCamera SyntheticCamera(int width = 320, int height = 240);

// Keyframe poses (world_from_cam): a short arc in front of the ellipsoid looking at it.
std::vector<Rigid3> SyntheticKeyframePoses(int count);

struct SyntheticFrame {
  Rigid3 world_from_cam;
  std::vector<Eigen::Vector3d> surface_points;  // world, one per rendered pixel (subsampled)
};

// Renders the keyframes into `sequence_dir` (rgb/, depth/, rgb.txt, depth.txt,
// associations.txt) and returns the map (sequence_dir set, paths relative to it).
MapData BuildSyntheticMap(const SyntheticRoom& room, const PinholeCamera& camera,
                          const std::vector<Rigid3>& poses, const std::string& sequence_dir,
                          std::vector<SyntheticFrame>* frames = nullptr);

}  // namespace voom::test
