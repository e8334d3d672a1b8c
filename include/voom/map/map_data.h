#pragma once
// Plain-data picture of a map: what map.voom holds and what the export layer and the
// viewer read. The live map (with its locks and graph pointers) converts to and from it.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/core/camera.h"
#include "voom/core/descriptor.h"
#include "voom/core/object_data.h"
#include "voom/core/rigid3.h"

namespace voom {

struct KeypointData {
  float u = 0, v = 0;       // undistorted pixel
  int octave = 0;           // pyramid level
  float angle = 0;          // degrees, as OpenCV
  float depth = -1;         // metres, -1 = none
  float u_right = -1;       // virtual stereo coordinate u - bf/z, -1 = none
};

struct KeyframeData {
  int64_t id = -1;
  double timestamp = 0;
  Rigid3 world_from_cam;
  std::string rgb_path;     // relative to the sequence folder
  std::string depth_path;   // relative to the sequence folder
  std::vector<KeypointData> keypoints;
  std::vector<Descriptor> descriptors;       // one per keypoint
  std::vector<int64_t> keypoint_point_ids;   // map point per keypoint, -1 = none
  int64_t parent_id = -1;                    // spanning tree parent, -1 = root
};

struct PointObservationData {
  int64_t keyframe_id = -1;
  int32_t keypoint_index = -1;
};

struct MapPointData {
  int64_t id = -1;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();   // world, metres
  std::array<uint8_t, 3> color = {128, 128, 128};        // RGB
  Descriptor descriptor{};                               // representative descriptor
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();      // mean viewing direction
  float min_distance = 0, max_distance = 0;              // scale-invariance range
  std::vector<PointObservationData> observations;
  int64_t object_id = -1;                                // object it is attached to, -1 = none
};

struct CovisibilityEdgeData {
  int64_t keyframe_a = -1, keyframe_b = -1;
  int32_t weight = 0;  // shared map points (or shared objects for the object graph)
};

// One tracked frame (keyframe or not) at its final pose: its reference keyframe's pose
// after the last bundle adjustment composed with the frame's pose relative to it, as in
// trajectory.txt. The dense products of every frame (`voom export --frames all`) use them.
struct FrameData {
  double timestamp = 0;
  Rigid3 world_from_cam;
  std::string rgb_path;     // relative to the sequence folder
  std::string depth_path;   // relative to the sequence folder
};

struct MapData {
  PinholeCamera camera;          // with the original distortion
  double depth_map_factor = 5000;
  double bf = 40;
  std::string sequence_dir;      // absolute path of the sequence when the map was saved
  std::vector<KeyframeData> keyframes;
  std::vector<MapPointData> points;
  std::vector<CovisibilityEdgeData> covisibility;         // point covisibility graph
  std::vector<CovisibilityEdgeData> object_covisibility;  // keyframes sharing objects
  std::vector<ObjectData> objects;
  std::vector<FrameData> frames;  // every tracked frame, in time order
  // Where the map came from (the file LoadMapFile read), for messages; not saved.
  std::string source;
  // "FILE: " for messages about the map's contents, or "" for a map built in memory.
  std::string MessagePrefix() const { return source.empty() ? std::string() : source + ": "; }

  const KeyframeData* FindKeyframe(int64_t id) const;
};

// map.voom: magic "VOOMMAP1", format version, payload size, FNV-1a checksum, then a
// cereal binary payload. Written atomically.
constexpr uint32_t kMapFileVersion = 2;        // written; 2 adds the tracked frames
constexpr uint32_t kOldestMapFileVersion = 1;  // still read (without tracked frames)
void SaveMapFile(const std::string& path, const MapData& map);
// Throws InputError naming the file: missing, not a map, unknown version, corrupted (a
// length prefix beyond the bytes left is refused before allocating), or contents no
// reader can use (the camera as a camera file is checked, non-finite poses, keypoint
// lists of different lengths, objects with non-positive axes).
MapData LoadMapFile(const std::string& path);
// The same from the file's bytes in memory; `path` names it in messages.
MapData ParseMapFile(const std::string& bytes, const std::string& path);

}  // namespace voom
