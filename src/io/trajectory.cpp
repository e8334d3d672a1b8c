#include "voom/io/trajectory.h"

#include <cmath>
#include <cstdio>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/io/text_lines.h"

namespace voom {

std::vector<StampedPose> ReadTumTrajectory(const std::string& path) {
  std::vector<StampedPose> poses;
  ForEachDataLine(path, [&](const std::vector<std::string>& f, size_t line) {
    if (f.size() != 8)
      throw InputError(path + ":" + std::to_string(line) + ": expected 8 fields 'timestamp tx ty tz qx qy qz qw', got " +
                       std::to_string(f.size()));
    double v[8];
    for (int i = 0; i < 8; ++i) v[i] = ParseDouble(f[i], path, line);
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (q.norm() < 1e-6) throw InputError(path + ":" + std::to_string(line) + ": zero quaternion");
    poses.push_back({v[0], Rigid3(q, Eigen::Vector3d(v[1], v[2], v[3]))});
  });
  return poses;
}

void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    char buffer[256];
    for (const auto& p : poses) {
      const auto& t = p.world_from_cam.translation();
      const auto& q = p.world_from_cam.rotation();
      std::snprintf(buffer, sizeof(buffer), "%.6f %.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", p.timestamp, t.x(), t.y(),
                    t.z(), q.x(), q.y(), q.z(), q.w());
      out << buffer;
    }
  });
}

}  // namespace voom
