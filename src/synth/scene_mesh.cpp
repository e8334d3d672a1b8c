#include "voom/synth/scene_mesh.h"

#include <algorithm>
#include <cmath>

#include "voom/core/atomic_file.h"
#include "voom/core/binary_io.h"
#include "voom/core/error.h"
#include "voom/objects/ellipsoid.h"

namespace voom::synth {

namespace {

// A parallelogram corner + s u + t v (s, t in [0, 1]) as a grid of cells no longer than
// max_edge, wound so that the triangles' normal points along `outward`.
void AddGrid(const Eigen::Vector3d& corner, const Eigen::Vector3d& u, const Eigen::Vector3d& v,
             const Eigen::Vector3d& outward, double max_edge, int primitive, SceneMesh* mesh) {
  const int nu = std::max(1, int(std::ceil(u.norm() / max_edge)));
  const int nv = std::max(1, int(std::ceil(v.norm() / max_edge)));
  const bool flip = u.cross(v).dot(outward) < 0;
  const int base = int(mesh->vertices.size());
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) mesh->vertices.push_back(corner + (double(i) / nu) * u + (double(j) / nv) * v);
  const auto index = [&](int i, int j) { return base + j * (nu + 1) + i; };
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int a = index(i, j), b = index(i + 1, j), c = index(i + 1, j + 1), d = index(i, j + 1);
      if (flip) {
        mesh->triangles.emplace_back(a, c, b);
        mesh->triangles.emplace_back(a, d, c);
      } else {
        mesh->triangles.emplace_back(a, b, c);
        mesh->triangles.emplace_back(a, c, d);
      }
      mesh->triangle_primitive.push_back(primitive);
      mesh->triangle_primitive.push_back(primitive);
    }
  }
}

}  // namespace

SceneMeshOptions CoarseSceneMeshOptions() {
  SceneMeshOptions options;
  options.max_edge = 0.5;
  return options;
}

Eigen::AlignedBox3d RoomBounds(const RoomLayout& layout) {
  return Eigen::AlignedBox3d(Eigen::Vector3d(-layout.half_x, -layout.half_y, 0),
                             Eigen::Vector3d(layout.half_x, layout.half_y, layout.height));
}

SceneMesh BuildSceneMesh(const SynthScene& scene, const Eigen::AlignedBox3d& bounds, const SceneMeshOptions& options) {
  if (!(options.max_edge > 0) || options.ellipsoid_slices < 3 || options.ellipsoid_stacks < 2)
    throw ConfigError("scene mesh: max_edge must be positive, ellipsoids need >= 3 slices and >= 2 stacks");
  SceneMesh mesh;
  for (size_t k = 0; k < scene.primitives().size(); ++k) {
    const Primitive& prim = scene.primitives()[k];
    const Eigen::Matrix3d rotation = prim.world_from_local.RotationMatrix();
    const Eigen::Vector3d origin = prim.world_from_local.translation();
    switch (prim.shape) {
      case Shape::kPlane: {
        const Eigen::Vector3d normal = rotation.col(2);
        int axis = 0;
        normal.cwiseAbs().maxCoeff(&axis);
        if (std::abs(normal[axis]) < 1 - 1e-9)
          throw ConfigError("scene mesh: plane '" + prim.name + "' is not axis-aligned");
        const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        Eigen::Vector3d corner = bounds.min();
        corner[axis] = origin[axis];
        Eigen::Vector3d u = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
        u[a1] = bounds.sizes()[a1];
        v[a2] = bounds.sizes()[a2];
        AddGrid(corner, u, v, normal, options.max_edge, int(k), &mesh);
        break;
      }
      case Shape::kBox: {
        const Eigen::Vector3d& h = prim.half_size;
        for (int axis = 0; axis < 3; ++axis) {
          for (double sign : {-1.0, 1.0}) {
            const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
            Eigen::Vector3d corner_local = -h, u_local = Eigen::Vector3d::Zero(), v_local = Eigen::Vector3d::Zero();
            corner_local[axis] = sign * h[axis];
            u_local[a1] = 2 * h[a1];
            v_local[a2] = 2 * h[a2];
            Eigen::Vector3d outward = Eigen::Vector3d::Zero();
            outward[axis] = sign;
            AddGrid(origin + rotation * corner_local, rotation * u_local, rotation * v_local, rotation * outward,
                    options.max_edge, int(k), &mesh);
          }
        }
        break;
      }
      case Shape::kEllipsoid: {
        Ellipsoid ellipsoid;
        ellipsoid.center = origin;
        ellipsoid.rotation = prim.world_from_local.rotation();
        ellipsoid.axes = prim.half_size;
        std::vector<Eigen::Vector3d> vertices;
        std::vector<Eigen::Vector3i> triangles;
        ellipsoid.Mesh(options.ellipsoid_stacks, options.ellipsoid_slices, &vertices, &triangles);
        const int base = int(mesh.vertices.size());
        mesh.vertices.insert(mesh.vertices.end(), vertices.begin(), vertices.end());
        for (const Eigen::Vector3i& t : triangles) {
          mesh.triangles.push_back(t + Eigen::Vector3i::Constant(base));
          mesh.triangle_primitive.push_back(int(k));
        }
        break;
      }
    }
  }
  return mesh;
}

SeenTriangles::SeenTriangles(const SceneMesh& mesh, double min_depth, double max_depth)
    : mesh_(mesh), seen_(mesh.triangles.size(), 0), min_depth_(min_depth), max_depth_(max_depth) {
  centroids_.reserve(mesh.triangles.size());
  for (const Eigen::Vector3i& t : mesh.triangles)
    centroids_.push_back((mesh.vertices[size_t(t[0])] + mesh.vertices[size_t(t[1])] + mesh.vertices[size_t(t[2])]) / 3);
}

void SeenTriangles::AddView(const PinholeCamera& camera, const Rigid3& world_from_cam, const cv::Mat& true_depth) {
  const Rigid3 cam_from_world = world_from_cam.Inverse();
  const Eigen::Matrix3d r = cam_from_world.RotationMatrix();
  const Eigen::Vector3d t = cam_from_world.translation();
  for (size_t i = 0; i < centroids_.size(); ++i) {
    if (seen_[i]) continue;
    const Eigen::Vector3d p = r * centroids_[i] + t;
    if (!(p.z() >= min_depth_ && p.z() <= max_depth_)) continue;
    const long u = std::lround(camera.fx * p.x() / p.z() + camera.cx);
    const long v = std::lround(camera.fy * p.y() / p.z() + camera.cy);
    if (u < 0 || v < 0 || u >= true_depth.cols || v >= true_depth.rows) continue;
    const float z = true_depth.at<float>(int(v), int(u));
    seen_[i] = z > 0 && std::abs(z - p.z()) <= 0.01 + 0.01 * p.z();
  }
}

size_t SeenTriangles::NumSeen() const { return size_t(std::count(seen_.begin(), seen_.end(), 1)); }

SceneMesh SeenTriangles::SeenPart() const {
  SceneMesh part;
  std::vector<int> remap(mesh_.vertices.size(), -1);
  for (size_t i = 0; i < mesh_.triangles.size(); ++i) {
    if (!seen_[i]) continue;
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      int& index = remap[size_t(mesh_.triangles[i][k])];
      if (index < 0) {
        index = int(part.vertices.size());
        part.vertices.push_back(mesh_.vertices[size_t(mesh_.triangles[i][k])]);
      }
      t[k] = index;
    }
    part.triangles.push_back(t);
    part.triangle_primitive.push_back(mesh_.triangle_primitive[i]);
  }
  return part;
}

void WriteSceneMeshPly(const std::string& path, const SceneMesh& mesh, const std::string& comment) {
  WriteFileAtomically(
      path,
      [&](std::ostream& out) {
        out << "ply\nformat binary_little_endian 1.0\ncomment " << comment << "\n"
            << "element vertex " << mesh.vertices.size() << "\n"
            << "property float x\nproperty float y\nproperty float z\n"
            << "element face " << mesh.triangles.size() << "\n"
            << "property list uchar int vertex_indices\nend_header\n";
        for (const Eigen::Vector3d& v : mesh.vertices)
          for (int d = 0; d < 3; ++d) PutLittleEndian<float>(out, float(v[d]));
        for (const Eigen::Vector3i& t : mesh.triangles) {
          PutLittleEndian<uint8_t>(out, 3);
          for (int d = 0; d < 3; ++d) PutLittleEndian<int32_t>(out, t[d]);
        }
      },
      /*binary=*/true);
}

}  // namespace voom::synth
