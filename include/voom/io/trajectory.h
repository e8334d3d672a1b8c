#pragma once
// TUM trajectory files: "timestamp tx ty tz qx qy qz qw", world_from_cam per line.
#include <optional>
#include <string>
#include <vector>

#include "voom/core/rigid3.h"

namespace voom {

struct StampedPose {
  double timestamp = 0;
  Rigid3 world_from_cam;
};

// Throws InputError naming the file and line for malformed lines.
std::vector<StampedPose> ReadTumTrajectory(const std::string& path);
// Written atomically, timestamps with 6 decimals and poses with 9 significant digits.
void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);

// The pose at `timestamp` from a trajectory sorted by time: interpolated (slerp, linear
// translation) between the poses just before and after it when both are within max_dt,
// else the nearest pose within max_dt; nullopt when there is none.
std::optional<Rigid3> PoseAt(const std::vector<StampedPose>& sorted_trajectory, double timestamp, double max_dt);

}  // namespace voom
