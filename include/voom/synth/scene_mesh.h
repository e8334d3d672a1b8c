#pragma once
// The true surface of a synthetic scene as a triangle mesh (scene_gt.ply), and the part of
// it a sequence's camera sees (scene_gt_seen.ply), so dense products are measured against
// truth with `voom compare`.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/synth/scene.h"

namespace voom::synth {

struct SceneMesh {
  std::vector<Eigen::Vector3d> vertices;     // world, metres
  std::vector<Eigen::Vector3i> triangles;    // counter-clockwise seen from the side the camera can be on
  std::vector<int> triangle_primitive;       // index into SynthScene::primitives()
};

struct SceneMeshOptions {
  // Flat faces (room planes, box faces) are split into a grid of cells no longer than
  // this on a side, so that visibility can be decided per triangle.
  double max_edge = 0.02;
  // Ellipsoids: UV spheres (Ellipsoid::Mesh). 128 x 64 keeps the facets within
  // a (1 - cos(pi / 64)) = 1.2e-3 a of the surface: 0.15 mm for the largest object (12 cm).
  int ellipsoid_slices = 128;
  int ellipsoid_stacks = 64;
};

// Flat faces in cells of up to 0.5 m: scene_gt.ply (flat faces need no finer cells for
// exact distances).
SceneMeshOptions CoarseSceneMeshOptions();

// The interior of the default room: planes are clipped to it.
Eigen::AlignedBox3d RoomBounds(const RoomLayout& layout = RoomLayout());

// Every primitive: planes (axis-aligned only; clipped to `bounds`, normals into the room),
// boxes (six faces, outward), ellipsoids (UV sphere). Throws ConfigError for a plane that
// is not axis-aligned.
SceneMesh BuildSceneMesh(const SynthScene& scene, const Eigen::AlignedBox3d& bounds,
                         const SceneMeshOptions& options = SceneMeshOptions());

// Which triangles a sequence sees: a triangle is seen when its centroid, projected into a
// view at a depth within [min_depth, max_depth], lands on a pixel whose ray-cast depth
// agrees with it within 1 cm + 1% (a z-buffer test on the noise-free depth).
class SeenTriangles {
 public:
  SeenTriangles(const SceneMesh& mesh, double min_depth, double max_depth);
  void AddView(const PinholeCamera& camera, const Rigid3& world_from_cam, const cv::Mat& true_depth);
  size_t NumSeen() const;
  // The mesh of the seen triangles only (vertices re-indexed).
  SceneMesh SeenPart() const;

 private:
  const SceneMesh& mesh_;
  std::vector<Eigen::Vector3d> centroids_;
  std::vector<char> seen_;
  double min_depth_, max_depth_;
};

// Binary little-endian PLY: float x, y, z per vertex, triangles as vertex_indices. Written
// atomically; `comment` goes into the header.
void WriteSceneMeshPly(const std::string& path, const SceneMesh& mesh, const std::string& comment);

}  // namespace voom::synth
