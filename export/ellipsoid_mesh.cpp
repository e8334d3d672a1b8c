#include "voom/export/ellipsoid_mesh.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

#include "voom/core/atomic_file.h"
#include "voom/core/binary_io.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"
#include "voom/objects/ellipsoid.h"

namespace voom {

TriangleMeshData MakeEllipsoidMesh(const Eigen::Vector3d& center, const Eigen::Vector3d& axes,
                                   const Eigen::Quaterniond& world_from_object, int slices,
                                   int stacks) {
  if (slices < 3 || stacks < 2) throw ConfigError("ellipsoid mesh: need >= 3 slices and >= 2 stacks");
  // The objects module owns the UV-sphere layout (the viewer draws the same mesh); the
  // export adds what files need on top: per-vertex normals.
  Ellipsoid ellipsoid;
  ellipsoid.center = center;
  ellipsoid.axes = axes;
  ellipsoid.rotation = world_from_object.normalized();
  TriangleMeshData mesh;
  ellipsoid.Mesh(stacks, slices, &mesh.vertices, &mesh.triangles);
  const Eigen::Matrix3d rotation = ellipsoid.rotation.toRotationMatrix();
  const Eigen::Vector3d inv_axes_sq = axes.cwiseProduct(axes).cwiseInverse();
  mesh.normals.reserve(mesh.vertices.size());
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d p_object = rotation.transpose() * (v - center);
    mesh.normals.push_back((rotation * p_object.cwiseProduct(inv_axes_sq)).normalized());
  }
  return mesh;
}

std::array<uint8_t, 3> CategoryColor(int category) {
  // Golden-ratio hue steps keep neighbouring category indices far apart in hue.
  const double hue = std::fmod(0.13 + 0.6180339887498949 * std::max(category, 0), 1.0) * 6.0;
  const double s = 0.65, v = 0.95;
  const int sector = int(hue) % 6;
  const double f = hue - std::floor(hue);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (sector) {
    case 0: r = v; g = t; b = p; break;
    case 1: r = q; g = v; b = p; break;
    case 2: r = p; g = v; b = t; break;
    case 3: r = p; g = q; b = v; break;
    case 4: r = t; g = p; b = v; break;
    default: r = v; g = p; b = q; break;
  }
  return {uint8_t(std::lround(255 * r)), uint8_t(std::lround(255 * g)), uint8_t(std::lround(255 * b))};
}

namespace {

std::string Underscored(std::string name) {
  for (char& ch : name) {
    if (ch == ' ') ch = '_';
  }
  return name;
}

std::string MaterialName(int category) { return "category_" + Underscored(CocoName(category)); }

}  // namespace

std::string ObjectGroupName(const ObjectData& object) {
  return "object_" + std::to_string(object.id) + "_" + Underscored(CocoName(object.category));
}

size_t WriteEllipsoidMeshes(const MapData& map, const std::string& ply_path,
                            const std::string& obj_path, int slices, int stacks) {
  std::vector<TriangleMeshData> meshes;
  meshes.reserve(map.objects.size());
  size_t num_vertices = 0, num_triangles = 0;
  for (const ObjectData& object : map.objects) {
    if (!object.center.allFinite() || !object.axes.allFinite() || !(object.axes.minCoeff() > 0) ||
        !object.rotation.coeffs().allFinite()) {
      throw InputError(map.MessagePrefix() + "object " + std::to_string(object.id) +
                       ": centre, axes or rotation not finite or axes not positive");
    }
    meshes.push_back(MakeEllipsoidMesh(object.center, object.axes, object.rotation, slices, stacks));
    num_vertices += meshes.back().vertices.size();
    num_triangles += meshes.back().triangles.size();
  }

  // PLY: doubles for the positions, because float rounding of metre-scale world
  // coordinates (~1e-7 m) would already break the quadric equation of a 5 cm object at
  // the 1e-6 level; every reader (PCL, Open3D, MeshLab) accepts double properties.
  WriteFileAtomically(
      ply_path,
      [&](std::ostream& out) {
        out << "ply\nformat binary_little_endian 1.0\n"
            << "comment voom ellipsoid objects: one closed UV-sphere mesh per object, "
               "coloured by category\n"
            << "element vertex " << num_vertices << "\n"
            << "property double x\nproperty double y\nproperty double z\n"
            << "property float nx\nproperty float ny\nproperty float nz\n"
            << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            << "element face " << num_triangles << "\n"
            << "property list uchar int vertex_indices\nend_header\n";
        for (size_t k = 0; k < meshes.size(); ++k) {
          const auto rgb = CategoryColor(map.objects[k].category);
          for (size_t i = 0; i < meshes[k].vertices.size(); ++i) {
            for (int d = 0; d < 3; ++d) PutLittleEndian<double>(out, meshes[k].vertices[i][d]);
            for (int d = 0; d < 3; ++d) PutLittleEndian<float>(out, float(meshes[k].normals[i][d]));
            for (int d = 0; d < 3; ++d) PutLittleEndian<uint8_t>(out, rgb[d]);
          }
        }
        int32_t offset = 0;
        for (const TriangleMeshData& mesh : meshes) {
          for (const Eigen::Vector3i& t : mesh.triangles) {
            PutLittleEndian<uint8_t>(out, 3);
            for (int d = 0; d < 3; ++d) PutLittleEndian<int32_t>(out, t[d] + offset);
          }
          offset += int32_t(mesh.vertices.size());
        }
      },
      /*binary=*/true);

  const std::filesystem::path mtl_path = std::filesystem::path(obj_path).replace_extension(".mtl");
  std::map<int, std::array<uint8_t, 3>> categories;
  for (const ObjectData& object : map.objects) categories[object.category] = CategoryColor(object.category);
  WriteFileAtomically(mtl_path.string(), [&](std::ostream& out) {
    out << "# voom ellipsoid objects: one material per COCO category\n";
    for (const auto& [category, rgb] : categories) {
      out << "newmtl " << MaterialName(category) << "\n";
      out << "Kd " << rgb[0] / 255.0 << " " << rgb[1] / 255.0 << " " << rgb[2] / 255.0 << "\n";
      out << "Ka 0 0 0\nKs 0.1 0.1 0.1\nNs 10\nd 1\nillum 2\n\n";
    }
  });

  WriteFileAtomically(obj_path, [&](std::ostream& out) {
    out << "# voom ellipsoid objects: group object_<id>_<category>, world frame, metres\n";
    out << "mtllib " << mtl_path.filename().string() << "\n";
    char line[160];
    size_t offset = 1;  // OBJ indices are 1-based and global across groups
    for (size_t k = 0; k < meshes.size(); ++k) {
      const ObjectData& object = map.objects[k];
      const TriangleMeshData& mesh = meshes[k];
      const auto rgb = CategoryColor(object.category);
      out << "g " << ObjectGroupName(object) << "\n";
      out << "usemtl " << MaterialName(object.category) << "\n";
      for (const Eigen::Vector3d& v : mesh.vertices) {
        // "v x y z r g b": the vertex-colour extension MeshLab and Open3D read.
        std::snprintf(line, sizeof(line), "v %.10g %.10g %.10g %.6g %.6g %.6g\n", v.x(), v.y(), v.z(),
                      rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0);
        out << line;
      }
      for (const Eigen::Vector3d& n : mesh.normals) {
        std::snprintf(line, sizeof(line), "vn %.6f %.6f %.6f\n", n.x(), n.y(), n.z());
        out << line;
      }
      for (const Eigen::Vector3i& t : mesh.triangles) {
        const size_t a = t[0] + offset, b = t[1] + offset, c = t[2] + offset;
        std::snprintf(line, sizeof(line), "f %zu//%zu %zu//%zu %zu//%zu\n", a, a, b, b, c, c);
        out << line;
      }
      offset += mesh.vertices.size();
    }
  });
  return meshes.size();
}

}  // namespace voom
