#pragma once
// Plain-data picture of an object landmark: what map.voom holds for it, what the object map
// converts to and from, and what objects.json records are made of.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace voom {

struct ObjectObservationData {
  int64_t keyframe_id = -1;
  int32_t category = 0;
  double score = 0;
  std::array<double, 5> ellipse{};  // cx, cy, semi-axis a, semi-axis b, theta (rad)
  std::array<double, 4> box{};      // x1, y1, x2, y2
};

struct ObjectData {
  int64_t id = -1;
  int32_t category = 0;                       // majority vote of the observations
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();           // semi-axes, metres
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // world_from_object
  double score = 0;
  std::vector<ObjectObservationData> observations;
  std::vector<int64_t> map_point_ids;
};

}  // namespace voom
