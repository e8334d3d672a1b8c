#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>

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
void serialize(Archive& ar, FrameData& f) {
  ar(f.timestamp, f.world_from_cam, f.rgb_path, f.depth_path);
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
// Version 1 ends after the objects; version 2 adds the tracked frames.
template <class Archive>
void SerializeMap(Archive& ar, MapData& m, uint32_t version) {
  ar(m.camera, m.depth_map_factor, m.bf, m.sequence_dir, m.keyframes, m.points, m.covisibility,
     m.object_covisibility, m.objects);
  if (version >= 2) ar(m.frames);
}

namespace {
// Reading side: a cereal archive over the payload in memory that knows how many bytes
// are left. Every length prefix is checked against them (and against a stated maximum)
// before the list or string is allocated, so a crafted count costs nothing: a map file
// of N bytes never allocates more than a small multiple of N.
class PayloadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class BoundedInputArchive : public cereal::InputArchive<BoundedInputArchive, cereal::AllowEmptyClassElision> {
 public:
  explicit BoundedInputArchive(std::string_view bytes)
      : InputArchive(this), next_(bytes.data()), left_(bytes.size()) {}

  void loadBinary(void* out, size_t n) {
    if (n == 0) return;  // an empty list's data() may be null, and memcpy's must not be
    if (n > left_) throw PayloadError("it ends inside a value (" + std::to_string(n) + " bytes needed, " +
                                      std::to_string(left_) + " left)");
    std::memcpy(out, next_, n);
    next_ += n;
    left_ -= n;
  }
  size_t left() const { return left_; }

  // A length prefix for `what`, each entry taking at least `min_bytes` in the payload.
  size_t LoadCount(const char* what, size_t min_bytes, uint64_t max_count) {
    uint64_t count = 0;
    loadBinary(&count, sizeof(count));
    if (count > max_count)
      throw PayloadError(std::string(what) + ": " + std::to_string(count) + " entries, more than the limit of " +
                         std::to_string(max_count));
    if (min_bytes > 0 && count > left_ / min_bytes)
      throw PayloadError(std::string(what) + ": the file claims " + std::to_string(count) + " entries of at least " +
                         std::to_string(min_bytes) + " bytes but only " + std::to_string(left_) + " bytes are left");
    return size_t(count);
  }

 private:
  const char* next_;
  size_t left_;
};

// Limits on what one map may hold. Lists: ids and keypoint indices are 32-bit in
// places. Strings: paths, at most PATH_MAX.
constexpr uint64_t kMaxListEntries = std::numeric_limits<int32_t>::max();
constexpr uint64_t kMaxStringBytes = 4096;

template <class T>
std::enable_if_t<std::is_arithmetic<T>::value> CEREAL_LOAD_FUNCTION_NAME(BoundedInputArchive& ar, T& t) {
  ar.loadBinary(&t, sizeof(t));
}
template <class T>
void CEREAL_LOAD_FUNCTION_NAME(BoundedInputArchive& ar, cereal::BinaryData<T>& data) {
  ar.loadBinary(data.data, size_t(data.size));
}

// What a list of T is called in messages.
template <class T> constexpr const char* kListName = "list";
template <> constexpr const char* kListName<KeyframeData> = "keyframes";
template <> constexpr const char* kListName<KeypointData> = "keypoints";
template <> constexpr const char* kListName<Descriptor> = "descriptors";
template <> constexpr const char* kListName<int64_t> = "ids";
template <> constexpr const char* kListName<MapPointData> = "map points";
template <> constexpr const char* kListName<PointObservationData> = "point observations";
template <> constexpr const char* kListName<CovisibilityEdgeData> = "covisibility edges";
template <> constexpr const char* kListName<ObjectObservationData> = "object observations";
template <> constexpr const char* kListName<ObjectData> = "objects";
template <> constexpr const char* kListName<FrameData> = "tracked frames";

// Fewest payload bytes a T can take: the size of a default T (empty lists and strings).
template <class T>
size_t MinSerializedBytes() {
  static const size_t bytes = [] {
    std::ostringstream out(std::ios::binary);
    cereal::BinaryOutputArchive ar(out);
    ar(T{});
    return out.str().size();
  }();
  return bytes;
}

// More specialised than cereal's own vector and string loads, so they win for this archive.
template <class T, class A>
void CEREAL_LOAD_FUNCTION_NAME(BoundedInputArchive& ar, std::vector<T, A>& list) {
  const size_t count = ar.LoadCount(kListName<T>, MinSerializedBytes<T>(), kMaxListEntries);
  list.resize(count);
  if constexpr (std::is_arithmetic<T>::value) {
    ar.loadBinary(list.data(), count * sizeof(T));
  } else {
    for (T& entry : list) ar(entry);
  }
}
template <class C, class Traits, class A>
void CEREAL_LOAD_FUNCTION_NAME(BoundedInputArchive& ar, std::basic_string<C, Traits, A>& text) {
  static_assert(sizeof(C) == 1, "narrow strings only");
  const size_t count = ar.LoadCount("a path", 1, kMaxStringBytes);
  text.resize(count);
  ar.loadBinary(text.data(), count);
}

// Contents: what the file holds must be usable by every reader (export, render), so a
// crafted value is refused here, naming the file, not deep inside a product.
void CheckMapContents(const MapData& map, const std::string& path) {
  try {
    map.camera.Check(path + " (the map's camera)");
  } catch (const ConfigError& e) {
    throw InputError(e.what());
  }
  const auto bad = [&](const std::string& what) { throw InputError(path + ": " + what); };
  if (!(std::isfinite(map.depth_map_factor) && map.depth_map_factor > 0)) bad("DepthMapFactor must be a positive number");
  if (!(std::isfinite(map.bf) && map.bf > 0)) bad("Camera.bf must be a positive number");
  const auto finite = [](std::initializer_list<double> values) {
    for (double v : values)
      if (!std::isfinite(v)) return false;
    return true;
  };
  for (size_t k = 0; k < map.keyframes.size(); ++k) {
    const KeyframeData& kf = map.keyframes[k];
    const std::string where = "keyframe " + std::to_string(kf.id) + " (entry " + std::to_string(k) + "): ";
    if (!std::isfinite(kf.timestamp)) bad(where + "timestamp is not finite");
    if (!kf.world_from_cam.IsFinite()) bad(where + "pose is not finite");
    if (kf.descriptors.size() != kf.keypoints.size() || kf.keypoint_point_ids.size() != kf.keypoints.size())
      bad(where + std::to_string(kf.keypoints.size()) + " keypoints but " + std::to_string(kf.descriptors.size()) +
          " descriptors and " + std::to_string(kf.keypoint_point_ids.size()) + " map point ids");
    for (const KeypointData& p : kf.keypoints) {
      if (!finite({p.u, p.v, p.angle, p.depth, p.u_right})) bad(where + "a keypoint is not finite");
    }
  }
  for (size_t i = 0; i < map.frames.size(); ++i) {
    const FrameData& f = map.frames[i];
    if (!std::isfinite(f.timestamp) || !f.world_from_cam.IsFinite())
      bad("tracked frame " + std::to_string(i) + ": timestamp or pose is not finite");
  }
  for (size_t i = 0; i < map.points.size(); ++i) {
    const MapPointData& p = map.points[i];
    if (!p.position.allFinite() || !p.normal.allFinite() || !finite({p.min_distance, p.max_distance}))
      bad("map point " + std::to_string(p.id) + " (entry " + std::to_string(i) + "): position, normal or distances not finite");
  }
  for (const auto* graph : {&map.covisibility, &map.object_covisibility}) {
    for (const CovisibilityEdgeData& e : *graph) {
      if (e.weight < 0)
        bad("covisibility edge " + std::to_string(e.keyframe_a) + "-" + std::to_string(e.keyframe_b) +
            ": negative weight " + std::to_string(e.weight));
    }
  }
  for (size_t i = 0; i < map.objects.size(); ++i) {
    const ObjectData& o = map.objects[i];
    const std::string where = "object " + std::to_string(o.id) + " (entry " + std::to_string(i) + "): ";
    if (!o.center.allFinite() || !o.axes.allFinite() || !(o.axes.minCoeff() > 0) || !o.rotation.coeffs().allFinite() ||
        !(o.rotation.norm() > 0) || !std::isfinite(o.score))
      bad(where + "centre, axes, rotation or score not finite, or axes not positive");
    for (const ObjectObservationData& ob : o.observations) {
      bool ok = std::isfinite(ob.score);
      for (double v : ob.ellipse) ok &= std::isfinite(v);
      for (double v : ob.box) ok &= std::isfinite(v);
      if (!ok) bad(where + "an observation's score, ellipse or box is not finite");
    }
  }
}
}  // namespace

namespace {
constexpr char kMagic[8] = {'V', 'O', 'O', 'M', 'M', 'A', 'P', '1'};

uint64_t Fnv1a(std::string_view data) {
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
    SerializeMap(ar, const_cast<MapData&>(map), kMapFileVersion);  // saving only reads it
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

MapData ParseMapFile(const std::string& bytes, const std::string& path) {
  uint32_t version = 0;
  uint64_t size = 0, checksum = 0;
  const size_t got = std::min(bytes.size(), sizeof(kMagic));
  if (std::memcmp(bytes.data(), kMagic, got) != 0) throw InputError(path + ": not a voom map file (wrong magic)");
  // A file that stops inside the magic is a truncated map (e.g. a copy cut short).
  if (got < sizeof(kMagic)) throw InputError(path + ": map file is empty or truncated (" + std::to_string(got) + " bytes)");
  const uint64_t header = sizeof(kMagic) + sizeof(version) + sizeof(size) + sizeof(checksum);
  if (bytes.size() < header) throw InputError(path + ": truncated map file header");
  std::memcpy(&version, bytes.data() + sizeof(kMagic), sizeof(version));
  std::memcpy(&size, bytes.data() + sizeof(kMagic) + sizeof(version), sizeof(size));
  std::memcpy(&checksum, bytes.data() + sizeof(kMagic) + sizeof(version) + sizeof(size), sizeof(checksum));
  if (version < kOldestMapFileVersion || version > kMapFileVersion)
    throw InputError(path + ": map file version " + std::to_string(version) + " is not supported (this voom reads versions " +
                     std::to_string(kOldestMapFileVersion) + " to " + std::to_string(kMapFileVersion) +
                     "); re-run `voom run` to rebuild the map");
  if (bytes.size() - header != size) throw InputError(path + ": map file is truncated or has trailing data (corrupted)");
  const std::string_view payload = std::string_view(bytes).substr(header);
  if (Fnv1a(payload) != checksum) throw InputError(path + ": map file checksum mismatch (corrupted)");
  MapData map;
  try {
    BoundedInputArchive ar(payload);
    SerializeMap(ar, map, version);
    if (ar.left() != 0) throw PayloadError(std::to_string(ar.left()) + " bytes after the map's last section");
  } catch (const std::exception& e) {
    throw InputError(path + ": map file payload is corrupted (" + std::string(e.what()) + ")");
  }
  CheckMapContents(map, path);
  map.source = path;
  return map;
}

MapData LoadMapFile(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw InputError(path + ": is a directory, not a map file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open map file");
  std::string bytes(sizeof(kMagic), '\0');
  in.read(bytes.data(), std::streamsize(bytes.size()));
  bytes.resize(size_t(in.gcount()));
  // Read the rest only of what starts like a map: another large file is refused unread.
  if (bytes.size() == sizeof(kMagic) && std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) == 0) {
    std::ostringstream rest(std::ios::binary);
    rest << in.rdbuf();
    bytes += rest.str();
  }
  return ParseMapFile(bytes, path);
}

}  // namespace voom
