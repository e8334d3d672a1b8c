#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <cereal/archives/binary.hpp>
#include <cereal/types/array.hpp>
#include <cereal/types/string.hpp>
#include <cereal/types/vector.hpp>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/map/map_data.h"

namespace voom {

template <class Archive>
void serialize(Archive& ar, PinholeCamera& c) {
  ar(c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.p1, c.p2, c.k3, c.width, c.height);
}
template <class Archive>
void save(Archive& ar, const Rigid3& t) {
  const auto& q = t.rotation();
  const auto& p = t.translation();
  ar(q.w(), q.x(), q.y(), q.z(), p.x(), p.y(), p.z());
}
template <class Archive>
void load(Archive& ar, Rigid3& t) {
  double w, x, y, z, px, py, pz;
  ar(w, x, y, z, px, py, pz);
  t = Rigid3(Eigen::Quaterniond(w, x, y, z), Eigen::Vector3d(px, py, pz));
}
template <class Archive>
void serialize(Archive& ar, KeypointData& k) {
  ar(k.u, k.v, k.octave, k.angle, k.depth, k.u_right);
}
template <class Archive>
void serialize(Archive& ar, KeyframeData& k) {
  ar(k.id, k.timestamp, k.world_from_cam, k.rgb_path, k.depth_path, k.keypoints, k.descriptors,
     k.keypoint_point_ids, k.parent_id);
}
template <class Archive>
void serialize(Archive& ar, PointObservationData& o) {
  ar(o.keyframe_id, o.keypoint_index);
}
}  // namespace voom

namespace Eigen {
template <class Archive>
void serialize(Archive& ar, Vector3d& v) {
  ar(v[0], v[1], v[2]);
}
template <class Archive>
void save(Archive& ar, const Quaterniond& q) {
  ar(q.w(), q.x(), q.y(), q.z());
}
template <class Archive>
void load(Archive& ar, Quaterniond& q) {
  double w, x, y, z;
  ar(w, x, y, z);
  q = Quaterniond(w, x, y, z);
}
}  // namespace Eigen

namespace voom {
template <class Archive>
void serialize(Archive& ar, MapPointData& p) {
  ar(p.id, p.position, p.color, p.descriptor, p.normal, p.min_distance, p.max_distance, p.observations, p.object_id);
}
template <class Archive>
void serialize(Archive& ar, CovisibilityEdgeData& e) {
  ar(e.keyframe_a, e.keyframe_b, e.weight);
}
template <class Archive>
void serialize(Archive& ar, ObjectObservationData& o) {
  ar(o.keyframe_id, o.category, o.score, o.ellipse, o.box);
}
template <class Archive>
void serialize(Archive& ar, ObjectData& o) {
  ar(o.id, o.category, o.center, o.axes, o.rotation, o.score, o.observations, o.map_point_ids);
}
template <class Archive>
void serialize(Archive& ar, MapData& m) {
  ar(m.camera, m.depth_map_factor, m.bf, m.sequence_dir, m.keyframes, m.points, m.covisibility,
     m.object_covisibility, m.objects);
}

namespace {
constexpr char kMagic[8] = {'V', 'O', 'O', 'M', 'M', 'A', 'P', '1'};

uint64_t Fnv1a(const std::string& data) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : data) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}
}  // namespace

const KeyframeData* MapData::FindKeyframe(int64_t id) const {
  for (const auto& k : keyframes)
    if (k.id == id) return &k;
  return nullptr;
}

void SaveMapFile(const std::string& path, const MapData& map) {
  std::ostringstream payload_stream(std::ios::binary);
  {
    cereal::BinaryOutputArchive ar(payload_stream);
    ar(map);
  }
  const std::string payload = payload_stream.str();
  const uint32_t version = kMapFileVersion;
  const uint64_t size = payload.size();
  const uint64_t checksum = Fnv1a(payload);
  WriteFileAtomically(
      path,
      [&](std::ostream& out) {
        out.write(kMagic, sizeof(kMagic));
        out.write(reinterpret_cast<const char*>(&version), sizeof(version));
        out.write(reinterpret_cast<const char*>(&size), sizeof(size));
        out.write(reinterpret_cast<const char*>(&checksum), sizeof(checksum));
        out.write(payload.data(), std::streamsize(payload.size()));
      },
      true);
}

MapData LoadMapFile(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw InputError(path + ": is a directory, not a map file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open map file");
  char magic[8];
  uint32_t version = 0;
  uint64_t size = 0, checksum = 0;
  in.read(magic, sizeof(magic));
  const auto got = size_t(in.gcount());
  if (std::memcmp(magic, kMagic, got) != 0) throw InputError(path + ": not a voom map file (wrong magic)");
  // A file that stops inside the magic is a truncated map (e.g. a copy cut short).
  if (got < sizeof(kMagic)) throw InputError(path + ": map file is empty or truncated (" + std::to_string(got) + " bytes)");
  in.read(reinterpret_cast<char*>(&version), sizeof(version));
  in.read(reinterpret_cast<char*>(&size), sizeof(size));
  in.read(reinterpret_cast<char*>(&checksum), sizeof(checksum));
  if (!in) throw InputError(path + ": truncated map file header");
  if (version != kMapFileVersion)
    throw InputError(path + ": map file version " + std::to_string(version) + " is not supported (this voom reads version " +
                     std::to_string(kMapFileVersion) + "); re-run `voom run` to rebuild the map");
  in.seekg(0, std::ios::end);
  const auto end = uint64_t(in.tellg());
  const uint64_t header = sizeof(kMagic) + sizeof(version) + sizeof(size) + sizeof(checksum);
  if (end < header || end - header != size) throw InputError(path + ": map file is truncated or has trailing data (corrupted)");
  in.seekg(std::streamoff(header));
  std::string payload(size, '\0');
  in.read(payload.data(), std::streamsize(size));
  if (!in || Fnv1a(payload) != checksum) throw InputError(path + ": map file checksum mismatch (corrupted)");
  MapData map;
  try {
    std::istringstream payload_stream(payload, std::ios::binary);
    cereal::BinaryInputArchive ar(payload_stream);
    ar(map);
  } catch (const std::exception& e) {
    throw InputError(path + ": map file payload is corrupted (" + std::string(e.what()) + ")");
  }
  return map;
}

}  // namespace voom
