#pragma once
// Closed triangle meshes of ellipsoid objects, and their PLY / OBJ writers.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/map/map_data.h"

namespace voom {

struct TriangleMeshData {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3d> normals;         // per vertex, unit (may be empty)
  std::vector<std::array<uint8_t, 3>> colors;   // per vertex RGB (may be empty)
  std::vector<Eigen::Vector3i> triangles;       // counter-clockwise seen from outside
};

// UV sphere (voom::Ellipsoid::Mesh) of `slices` meridians (>= 3) and `stacks` bands (>= 2), scaled by the
// semi-axes and moved by world_from_object: x_w = R diag(axes) s + center, s on the unit
// sphere. Closed and 2-manifold (one vertex per pole), so every vertex satisfies
// x_o^T diag(1/a^2, 1/b^2, 1/c^2) x_o = 1 with x_o = R^T (x_w - center).
// Normals: R diag(1/axes^2) x_o / |.|, the gradient of the quadric.
TriangleMeshData MakeEllipsoidMesh(const Eigen::Vector3d& center, const Eigen::Vector3d& axes,
                                   const Eigen::Quaterniond& world_from_object, int slices,
                                   int stacks);

// Distinct, stable colour per COCO category (golden-ratio hue walk), RGB.
std::array<uint8_t, 3> CategoryColor(int category);

// "object_<id>_<COCO name with spaces as _>", the OBJ group name of an object.
std::string ObjectGroupName(const ObjectData& object);

// ellipsoids.ply (binary little endian, per-vertex normals and colours, all objects in
// one mesh), ellipsoids.obj with a group and material per object, and ellipsoids.mtl
// (one material per category, Kd = category colour). Written atomically. Returns the
// number of objects written.
size_t WriteEllipsoidMeshes(const MapData& map, const std::string& ply_path,
                            const std::string& obj_path, int slices, int stacks);

}  // namespace voom
