#include "voom/io/trajectory.h"

#include <algorithm>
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

std::optional<Rigid3> PoseAt(const std::vector<StampedPose>& trajectory, double timestamp, double max_dt) {
  const auto after = std::lower_bound(trajectory.begin(), trajectory.end(), timestamp,
                                      [](const StampedPose& p, double t) { return p.timestamp < t; });
  const bool has_after = after != trajectory.end() && after->timestamp - timestamp <= max_dt;
  const bool has_before = after != trajectory.begin() && timestamp - std::prev(after)->timestamp <= max_dt;
  if (has_after && after->timestamp == timestamp) return after->world_from_cam;
  if (has_before && has_after) {
    const StampedPose& a = *std::prev(after);
    const double t = (timestamp - a.timestamp) / (after->timestamp - a.timestamp);
    return Rigid3::Interpolate(a.world_from_cam, after->world_from_cam, t);
  }
  if (has_after) return after->world_from_cam;
  if (has_before) return std::prev(after)->world_from_cam;
  return std::nullopt;
}

}  // namespace voom
