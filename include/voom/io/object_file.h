#pragma once
// objects.json (from `voom run`) and objects_gt.json (from `voom synth`) share one
// schema: {"objects": [{"id", "category", "category_name", "shape": "ellipsoid"|"box",
// "center": [x,y,z], "axes": [a,b,c], "rotation": [qx,qy,qz,qw], ...}]} in world
// coordinates, metres. `rotation` is world_from_object; `axes` are semi-axes along the
// object's x, y, z (a box: half-extents, compared as its inscribed ellipsoid).
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/core/object_data.h"

namespace voom {

struct ObjectRecord {
  int id = 0;
  int category = 0;
  std::string shape = "ellipsoid";  // "ellipsoid" | "box"
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // world_from_object
  // Estimated objects only (0 / empty in ground truth).
  int observations = 0;
  double score = 0;
  std::vector<int64_t> map_points;
};

// The record of an estimated object (an ellipsoid) as objects.json lists it.
ObjectRecord ToObjectRecord(const ObjectData& object);

// Throws InputError naming the file and the object index.
std::vector<ObjectRecord> ReadObjectFile(const std::string& path);
void WriteObjectFile(const std::string& path, const std::vector<ObjectRecord>& objects, bool estimated);

}  // namespace voom
