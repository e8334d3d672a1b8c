// map.voom: every field survives a save/load exactly; damaged files (truncated, a
// flipped byte, wrong magic, another version, trailing bytes) are InputErrors that say
// what is wrong, never a crash or a silently wrong map. Crafted files (valid checksum
// over a payload cut short, flipped or with absurd counts) are refused before anything
// large is allocated, and contents no reader can use are refused naming the file.
#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <new>
#include <string>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/map/map_data.h"

// Live heap bytes while a parse runs (only when g_tracking): a structural bound on what
// a crafted file can make the reader allocate, independent of the machine's load.
namespace {
std::atomic<bool> g_tracking{false};
int64_t g_live = 0, g_peak = 0;
}  // namespace

// Every scalar form of new and delete is replaced, the nothrow ones included: a form left
// out would come from the runtime (under ASan its own allocator) and be freed here with
// std::free — ASan reported exactly that (alloc-dealloc-mismatch) for std::stable_sort's
// temporary buffer, which libstdc++ takes with the nothrow new and returns with delete.
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p != nullptr && g_tracking) {
    g_live += int64_t(malloc_usable_size(p));
    g_peak = std::max(g_peak, g_live);
  }
  return p;
}
void* operator new(size_t n) {
  void* p = operator new(n, std::nothrow);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void operator delete(void* p) noexcept {
  if (p != nullptr && g_tracking) g_live -= int64_t(malloc_usable_size(p));
  std::free(p);
}
void operator delete(void* p, size_t) noexcept { operator delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { operator delete(p); }

namespace voom {
namespace {

namespace fs = std::filesystem;

constexpr size_t kHeaderBytes = 8 + 4 + 8 + 8;  // magic, version, payload size, checksum

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string LoadErrorOf(const std::string& path) {
  try {
    LoadMapFile(path);
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected InputError, the map loaded";
  return {};
}

Descriptor RandomDescriptor(std::mt19937& rng) {
  Descriptor d;
  for (auto& b : d) b = uint8_t(rng());
  return d;
}

Eigen::Quaterniond RandomQuaternion(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

// A small but complete map: every container non-empty, awkward values included
// (negative ids, -1 sentinels, extreme floats, empty and non-ASCII strings).
MapData MakeMap(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-5, 5);
  std::uniform_real_distribution<float> uf(0, 640);
  MapData map;
  map.camera = test::Fr1Camera();
  map.depth_map_factor = 5208;
  map.bf = 40.123;
  map.sequence_dir = "/data/tum/rgbd_dataset_freiburg1_rpy dir with spaces/ü";
  for (int k = 0; k < 5; ++k) {
    KeyframeData kf;
    kf.id = 10 * k + 3;
    kf.timestamp = 1305031229.528748 + 0.1 * k;
    kf.world_from_cam = Rigid3(RandomQuaternion(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)));
    kf.rgb_path = "rgb/" + std::to_string(kf.timestamp) + ".png";
    kf.depth_path = k == 2 ? "" : "depth/" + std::to_string(kf.timestamp) + ".png";
    const int n = k == 4 ? 0 : 20 + k;  // one keyframe without keypoints
    for (int i = 0; i < n; ++i) {
      KeypointData p;
      p.u = uf(rng);
      p.v = uf(rng) * 0.75f;
      p.octave = i % 8;
      p.angle = uf(rng) * 0.5625f;
      p.depth = i % 3 ? uf(rng) / 100 : -1.0f;
      p.u_right = p.depth > 0 ? p.u - 40.123f / p.depth : -1.0f;
      kf.keypoints.push_back(p);
      kf.descriptors.push_back(RandomDescriptor(rng));
      kf.keypoint_point_ids.push_back(i % 4 ? int64_t(1000 + i) : -1);
    }
    kf.parent_id = k == 0 ? -1 : 10 * (k - 1) + 3;
    map.keyframes.push_back(kf);
  }
  map.keyframes[1].keypoints[0].u = std::numeric_limits<float>::denorm_min();
  map.keyframes[1].keypoints[1].angle = -0.0f;
  for (int i = 0; i < 30; ++i) {
    MapPointData p;
    p.id = 1000 + i;
    p.position = {u(rng), u(rng), u(rng)};
    p.color = {uint8_t(rng()), uint8_t(rng()), uint8_t(rng())};
    p.descriptor = RandomDescriptor(rng);
    p.normal = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    p.min_distance = float(0.1 + i);
    p.max_distance = float(2.5 * (i + 1));
    for (int o = 0; o < 1 + i % 4; ++o) p.observations.push_back({int64_t(10 * o + 3), int32_t(i)});
    p.object_id = i % 3 ? -1 : int64_t(7 + i % 2);
    map.points.push_back(p);
  }
  map.points[0].position = {1e-300, -1e300, std::numeric_limits<double>::epsilon()};
  map.points[1].observations.clear();
  map.covisibility = {{3, 13, 40}, {13, 23, 17}, {3, 23, 15}, {23, 33, 0}};
  map.object_covisibility = {{3, 33, 2}, {-5, 43, 1}};
  for (int o = 0; o < 3; ++o) {
    ObjectData obj;
    obj.id = 7 + o;
    obj.category = o == 0 ? 62 : 41 + o;
    obj.center = {u(rng), u(rng), u(rng)};
    obj.axes = {0.1 + o, 0.2, 0.3 * (o + 1)};
    obj.rotation = RandomQuaternion(rng);
    obj.score = 0.25 * (o + 1);
    for (int k = 0; k < 2 + o; ++k) {
      ObjectObservationData ob;
      ob.keyframe_id = 10 * k + 3;
      ob.category = k % 2 ? 63 : 62;
      ob.score = 0.1 * (k + 1);
      ob.ellipse = {u(rng) + 320, u(rng) + 240, 30.5, 12.25, u(rng) / 5};
      ob.box = {100, 120.5, 160, 150.75};
      obj.observations.push_back(ob);
    }
    for (int p = 0; p < 4 * o; ++p) obj.map_point_ids.push_back(1000 + 3 * p);
    map.objects.push_back(obj);
  }
  for (int f = 0; f < 7; ++f) {
    FrameData frame;
    frame.timestamp = 1305031229.528748 + 0.033 * f;
    frame.world_from_cam = Rigid3(RandomQuaternion(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)));
    frame.rgb_path = "rgb/" + std::to_string(frame.timestamp) + ".png";
    frame.depth_path = f == 3 ? "" : "depth/" + std::to_string(frame.timestamp) + ".png";
    map.frames.push_back(frame);
  }
  return map;
}

// Bitwise comparison of doubles/floats: exact, and -0.0 differs from 0.0.
template <class T>
bool Same(T a, T b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

void ExpectSameMap(const MapData& a, const MapData& b) {
  const PinholeCamera &ca = a.camera, &cb = b.camera;
  for (auto [x, y] : {std::pair{ca.fx, cb.fx}, {ca.fy, cb.fy}, {ca.cx, cb.cx}, {ca.cy, cb.cy}, {ca.k1, cb.k1},
                      {ca.k2, cb.k2}, {ca.p1, cb.p1}, {ca.p2, cb.p2}, {ca.k3, cb.k3}})
    EXPECT_TRUE(Same(x, y)) << x << " vs " << y;
  EXPECT_EQ(ca.width, cb.width);
  EXPECT_EQ(ca.height, cb.height);
  EXPECT_TRUE(Same(a.depth_map_factor, b.depth_map_factor));
  EXPECT_TRUE(Same(a.bf, b.bf));
  EXPECT_EQ(a.sequence_dir, b.sequence_dir);

  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  for (size_t k = 0; k < a.keyframes.size(); ++k) {
    const KeyframeData &x = a.keyframes[k], &y = b.keyframes[k];
    EXPECT_EQ(x.id, y.id);
    EXPECT_TRUE(Same(x.timestamp, y.timestamp));
    EXPECT_EQ(x.world_from_cam.rotation().coeffs(), y.world_from_cam.rotation().coeffs()) << "keyframe " << k;
    EXPECT_EQ(x.world_from_cam.translation(), y.world_from_cam.translation());
    EXPECT_EQ(x.rgb_path, y.rgb_path);
    EXPECT_EQ(x.depth_path, y.depth_path);
    EXPECT_EQ(x.parent_id, y.parent_id);
    EXPECT_EQ(x.keypoint_point_ids, y.keypoint_point_ids);
    EXPECT_EQ(x.descriptors, y.descriptors);
    ASSERT_EQ(x.keypoints.size(), y.keypoints.size());
    for (size_t i = 0; i < x.keypoints.size(); ++i) {
      const KeypointData &p = x.keypoints[i], &q = y.keypoints[i];
      EXPECT_TRUE(Same(p.u, q.u) && Same(p.v, q.v) && Same(p.angle, q.angle) && Same(p.depth, q.depth) &&
                  Same(p.u_right, q.u_right))
          << "keyframe " << k << " keypoint " << i;
      EXPECT_EQ(p.octave, q.octave);
    }
  }
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    const MapPointData &p = a.points[i], &q = b.points[i];
    EXPECT_EQ(p.id, q.id);
    EXPECT_EQ(p.position, q.position) << "point " << i;
    EXPECT_EQ(p.color, q.color);
    EXPECT_EQ(p.descriptor, q.descriptor);
    EXPECT_EQ(p.normal, q.normal);
    EXPECT_TRUE(Same(p.min_distance, q.min_distance));
    EXPECT_TRUE(Same(p.max_distance, q.max_distance));
    ASSERT_EQ(p.observations.size(), q.observations.size());
    for (size_t o = 0; o < p.observations.size(); ++o) {
      EXPECT_EQ(p.observations[o].keyframe_id, q.observations[o].keyframe_id);
      EXPECT_EQ(p.observations[o].keypoint_index, q.observations[o].keypoint_index);
    }
    EXPECT_EQ(p.object_id, q.object_id);
  }
  for (const auto* graphs : {&a.covisibility, &a.object_covisibility}) {
    const auto& other = graphs == &a.covisibility ? b.covisibility : b.object_covisibility;
    ASSERT_EQ(graphs->size(), other.size());
    for (size_t e = 0; e < other.size(); ++e) {
      EXPECT_EQ((*graphs)[e].keyframe_a, other[e].keyframe_a);
      EXPECT_EQ((*graphs)[e].keyframe_b, other[e].keyframe_b);
      EXPECT_EQ((*graphs)[e].weight, other[e].weight);
    }
  }
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t o = 0; o < a.objects.size(); ++o) {
    const ObjectData &x = a.objects[o], &y = b.objects[o];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.category, y.category);
    EXPECT_EQ(x.center, y.center);
    EXPECT_EQ(x.axes, y.axes);
    EXPECT_EQ(x.rotation.coeffs(), y.rotation.coeffs());
    EXPECT_TRUE(Same(x.score, y.score));
    EXPECT_EQ(x.map_point_ids, y.map_point_ids);
    ASSERT_EQ(x.observations.size(), y.observations.size());
    for (size_t k = 0; k < x.observations.size(); ++k) {
      EXPECT_EQ(x.observations[k].keyframe_id, y.observations[k].keyframe_id);
      EXPECT_EQ(x.observations[k].category, y.observations[k].category);
      EXPECT_TRUE(Same(x.observations[k].score, y.observations[k].score));
      EXPECT_EQ(x.observations[k].ellipse, y.observations[k].ellipse);
      EXPECT_EQ(x.observations[k].box, y.observations[k].box);
    }
  }
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t f = 0; f < a.frames.size(); ++f) {
    const FrameData &x = a.frames[f], &y = b.frames[f];
    EXPECT_TRUE(Same(x.timestamp, y.timestamp)) << "frame " << f;
    EXPECT_EQ(x.world_from_cam.rotation().coeffs(), y.world_from_cam.rotation().coeffs()) << "frame " << f;
    EXPECT_EQ(x.world_from_cam.translation(), y.world_from_cam.translation()) << "frame " << f;
    EXPECT_EQ(x.rgb_path, y.rgb_path);
    EXPECT_EQ(x.depth_path, y.depth_path);
  }
}

TEST(MapFile, RoundTripKeepsEveryFieldExactly) {
  const std::string dir = test::TempDir("map");
  for (uint32_t seed : {1u, 2u, 3u}) {
    const MapData map = MakeMap(seed);
    const std::string path = dir + "/map.voom";
    SaveMapFile(path, map);
    const MapData back = LoadMapFile(path);
    ExpectSameMap(map, back);
    // Saving what was loaded gives the same bytes (nothing drifts across cycles).
    const std::string again = dir + "/again.voom";
    SaveMapFile(again, back);
    EXPECT_EQ(ReadBytes(again), ReadBytes(path));
  }
  // Only the two maps are left: no temporaries.
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 2u);
}

TEST(MapFile, ManyPosesRoundTripBitExactly) {
  // Poses as the optimisers produce them (compositions of unnormalised inputs): the
  // loaded Rigid3 must hold the same quaternion bits, not a re-normalised neighbour.
  std::mt19937 rng(77);
  std::normal_distribution<double> n(0, 1);
  MapData map;
  map.camera = test::Fr1Camera();
  for (int k = 0; k < 2000; ++k) {
    KeyframeData kf;
    kf.id = k;
    const Rigid3 a(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)), Eigen::Vector3d(n(rng), n(rng), n(rng)));
    const Rigid3 b(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)), Eigen::Vector3d(n(rng), n(rng), n(rng)));
    kf.world_from_cam = a * b.Inverse();
    map.keyframes.push_back(kf);
  }
  const std::string path = test::TempDir("map") + "/poses.voom";
  SaveMapFile(path, map);
  const MapData back = LoadMapFile(path);
  ASSERT_EQ(back.keyframes.size(), map.keyframes.size());
  for (size_t k = 0; k < map.keyframes.size(); ++k) {
    ASSERT_EQ(back.keyframes[k].world_from_cam.rotation().coeffs(), map.keyframes[k].world_from_cam.rotation().coeffs())
        << "keyframe " << k;
    ASSERT_EQ(back.keyframes[k].world_from_cam.translation(), map.keyframes[k].world_from_cam.translation());
  }
}

TEST(MapFile, EmptyMapRoundTrips) {
  const std::string path = test::TempDir("map") + "/empty.voom";
  MapData empty;
  empty.camera = test::Fr1Camera();
  SaveMapFile(path, empty);
  const MapData back = LoadMapFile(path);
  EXPECT_TRUE(back.keyframes.empty());
  EXPECT_TRUE(back.points.empty());
  EXPECT_TRUE(back.objects.empty());
  EXPECT_EQ(back.depth_map_factor, 5000.0);
  EXPECT_EQ(back.sequence_dir, "");
}

TEST(MapFile, HeaderLayout) {
  const std::string path = test::TempDir("map") + "/map.voom";
  SaveMapFile(path, MakeMap(4));
  const std::string bytes = ReadBytes(path);
  ASSERT_GT(bytes.size(), kHeaderBytes);
  EXPECT_EQ(bytes.substr(0, 8), "VOOMMAP1");
  uint32_t version;
  uint64_t size;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&size, bytes.data() + 12, 8);
  EXPECT_EQ(version, kMapFileVersion);
  EXPECT_EQ(size, bytes.size() - kHeaderBytes);
}

TEST(MapFile, FindKeyframe) {
  const MapData map = MakeMap(5);
  ASSERT_NE(map.FindKeyframe(23), nullptr);
  EXPECT_EQ(map.FindKeyframe(23)->id, 23);
  EXPECT_EQ(map.FindKeyframe(23), &map.keyframes[2]);
  EXPECT_EQ(map.FindKeyframe(24), nullptr);
  EXPECT_EQ(map.FindKeyframe(-1), nullptr);
}

class DamagedMapFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::TempDir("damaged");
    good_ = dir_ + "/good.voom";
    SaveMapFile(good_, MakeMap(6));
    bytes_ = ReadBytes(good_);
    bad_ = dir_ + "/bad.voom";
  }
  std::string dir_, good_, bad_, bytes_;
};

TEST_F(DamagedMapFile, TruncatedFilesAreRejected) {
  // Cut inside the payload, at the header boundary, inside the header, inside the magic.
  for (size_t keep : {bytes_.size() - 1, bytes_.size() / 2, kHeaderBytes + 1, kHeaderBytes, kHeaderBytes - 1,
                      size_t(12), size_t(9), size_t(8), size_t(5), size_t(0)}) {
    WriteBytes(bad_, bytes_.substr(0, keep));
    const std::string msg = LoadErrorOf(bad_);
    EXPECT_TRUE(Contains(msg, bad_)) << keep << ": " << msg;
    EXPECT_TRUE(Contains(msg, "truncated")) << "kept " << keep << " bytes: " << msg;
  }
}

TEST_F(DamagedMapFile, FlippedPayloadBytesFailTheChecksum) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 50; ++trial) {
    std::string damaged = bytes_;
    const size_t at = kHeaderBytes + rng() % (bytes_.size() - kHeaderBytes);
    damaged[at] = char(damaged[at] ^ (1 << (rng() % 8)));
    WriteBytes(bad_, damaged);
    const std::string msg = LoadErrorOf(bad_);
    EXPECT_TRUE(Contains(msg, bad_)) << msg;
    EXPECT_TRUE(Contains(msg, "checksum")) << "byte " << at << ": " << msg;
  }
  // A flipped byte in the stored checksum itself.
  std::string damaged = bytes_;
  damaged[kHeaderBytes - 1] = char(damaged[kHeaderBytes - 1] ^ 0x10);
  WriteBytes(bad_, damaged);
  EXPECT_TRUE(Contains(LoadErrorOf(bad_), "checksum"));
}

TEST_F(DamagedMapFile, WrongMagicIsNotAMap) {
  for (size_t at : {size_t(0), size_t(3), size_t(7)}) {
    std::string damaged = bytes_;
    damaged[at] = 'X';
    WriteBytes(bad_, damaged);
    const std::string msg = LoadErrorOf(bad_);
    EXPECT_TRUE(Contains(msg, bad_)) << msg;
    EXPECT_TRUE(Contains(msg, "not a voom map")) << msg;
  }
  // Some other file entirely.
  WriteBytes(bad_, "ply\nformat ascii 1.0\nelement vertex 0\nend_header\n");
  EXPECT_TRUE(Contains(LoadErrorOf(bad_), "not a voom map"));
}

TEST_F(DamagedMapFile, OtherVersionsAreRejectedWithBothNumbers) {
  for (uint32_t version : {kMapFileVersion + 1, 0u, 1000u}) {
    std::string damaged = bytes_;
    std::memcpy(damaged.data() + 8, &version, 4);
    WriteBytes(bad_, damaged);
    const std::string msg = LoadErrorOf(bad_);
    EXPECT_TRUE(Contains(msg, bad_)) << msg;
    EXPECT_TRUE(Contains(msg, "version " + std::to_string(version))) << msg;
    EXPECT_TRUE(Contains(msg, "versions " + std::to_string(kOldestMapFileVersion) + " to " +
                                  std::to_string(kMapFileVersion)))
        << msg;
  }
}


TEST_F(DamagedMapFile, WrongSizeOrTrailingBytesAreRejected) {
  WriteBytes(bad_, bytes_ + "extra");
  std::string msg = LoadErrorOf(bad_);
  EXPECT_TRUE(Contains(msg, bad_)) << msg;
  EXPECT_TRUE(Contains(msg, "trailing")) << msg;
  // A size field that claims an absurd payload must not allocate it.
  std::string damaged = bytes_;
  const uint64_t huge = uint64_t(1) << 62;
  std::memcpy(damaged.data() + 12, &huge, 8);
  WriteBytes(bad_, damaged);
  msg = LoadErrorOf(bad_);
  EXPECT_TRUE(Contains(msg, bad_)) << msg;
}

TEST_F(DamagedMapFile, ValidHeaderOverGarbagePayloadIsAnInputError) {
  // A payload too short to hold the map, with a header whose size and checksum match:
  // the deserialiser's failure must come out as an InputError.
  const std::string payload = "abc";
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : payload) {
    h ^= c;
    h *= 1099511628211ull;
  }
  std::string file = "VOOMMAP1";
  const uint32_t version = kMapFileVersion;
  const uint64_t size = payload.size();
  file.append(reinterpret_cast<const char*>(&version), 4);
  file.append(reinterpret_cast<const char*>(&size), 8);
  file.append(reinterpret_cast<const char*>(&h), 8);
  file += payload;
  WriteBytes(bad_, file);
  const std::string msg = LoadErrorOf(bad_);
  EXPECT_TRUE(Contains(msg, bad_)) << msg;
  EXPECT_TRUE(Contains(msg, "corrupted")) << msg;
}

TEST_F(DamagedMapFile, MissingFileAndDirectory) {
  const std::string missing = dir_ + "/missing.voom";
  EXPECT_TRUE(Contains(LoadErrorOf(missing), missing));
  EXPECT_TRUE(Contains(LoadErrorOf(dir_), dir_));
}

TEST_F(DamagedMapFile, FailedSaveLeavesTheOldMap) {
  EXPECT_THROW(SaveMapFile(dir_ + "/no/such/dir/map.voom", MakeMap(1)), OutputError);
  // The good file is untouched by a failed save elsewhere and still loads.
  EXPECT_EQ(ReadBytes(good_), bytes_);
  EXPECT_NO_THROW(LoadMapFile(good_));
}

// --- Crafted files: a valid header and checksum over a payload that lies ------------

uint64_t Checksum(const std::string& payload) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a, as the format states
  for (unsigned char c : payload) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// A whole map file around `payload`, with its size and checksum recomputed.
std::string FileAround(const std::string& payload, uint32_t version = kMapFileVersion) {
  std::string file = "VOOMMAP1";
  const uint64_t size = payload.size(), checksum = Checksum(payload);
  file.append(reinterpret_cast<const char*>(&version), 4);
  file.append(reinterpret_cast<const char*>(&size), 8);
  file.append(reinterpret_cast<const char*>(&checksum), 8);
  return file + payload;
}

std::string PayloadOf(const MapData& map) {
  const std::string path = test::TempDir("crafted") + "/map.voom";
  SaveMapFile(path, map);
  return ReadBytes(path).substr(kHeaderBytes);
}

// A version-1 file (written before the tracked frames existed: the same payload without
// the frames list at its end) still loads, everything but the frames intact.
TEST_F(DamagedMapFile, VersionOneMapsLoadWithoutTrackedFrames) {
  static_assert(kMapFileVersion == 2, "update this test for the new version");
  MapData map = MakeMap(9);
  map.frames.clear();
  SaveMapFile(good_, map);
  std::string payload = ReadBytes(good_).substr(kHeaderBytes);
  ASSERT_GE(payload.size(), 8u);
  payload.resize(payload.size() - 8);  // the frames list's count, zero
  WriteBytes(bad_, FileAround(payload, 1));
  const MapData loaded = LoadMapFile(bad_);
  ExpectSameMap(map, loaded);
  EXPECT_TRUE(loaded.frames.empty());
}

// Offset of the keyframe count in the payload: camera (9 doubles, 2 ints), depth factor,
// bf, then the sequence folder (length + bytes).
size_t KeyframeCountOffset(const MapData& map) { return 9 * 8 + 2 * 4 + 8 + 8 + 8 + map.sequence_dir.size(); }

struct ParseOutcome {
  bool loaded = false;
  std::string error;      // the InputError's message when not loaded
  int64_t peak_bytes = 0;  // heap bytes live at most during the parse
  double seconds = 0;
};

constexpr const char* kCraftedName = "/crafted/map.voom";

// Parses in memory (no file system in the loop); any exception but InputError fails.
ParseOutcome Parse(const std::string& file) {
  ParseOutcome out;
  const auto start = std::chrono::steady_clock::now();
  g_live = g_peak = 0;
  g_tracking = true;
  try {
    ParseMapFile(file, kCraftedName);
    out.loaded = true;
  } catch (const InputError& e) {
    out.error = e.what();
  } catch (const std::exception& e) {
    g_tracking = false;
    ADD_FAILURE() << "not an InputError: " << e.what();
  }
  g_tracking = false;
  out.peak_bytes = g_peak;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

// The reader may hold the map it builds (about the payload's size in memory, a few
// times that while a list is half read) and no more: 8x the file plus a fixed 64 KB.
int64_t AllocationBound(const std::string& file) { return 8 * int64_t(file.size()) + (64 << 10); }

void ExpectRefused(const ParseOutcome& r, const std::string& what) {
  EXPECT_FALSE(r.loaded) << what;
  EXPECT_TRUE(Contains(r.error, kCraftedName)) << what << ": " << r.error;
}

class CraftedMapFile : public ::testing::Test {
 protected:
  void SetUp() override {
    map_ = MakeMap(6);
    payload_ = PayloadOf(map_);
  }
  MapData map_;
  std::string payload_;
};

TEST_F(CraftedMapFile, TheValidPayloadParses) {
  const std::string file = FileAround(payload_);
  const ParseOutcome r = Parse(file);
  ASSERT_TRUE(r.loaded) << r.error;
  EXPECT_LE(r.peak_bytes, AllocationBound(file));
  EXPECT_EQ(ParseMapFile(file, kCraftedName).source, kCraftedName);
}

TEST_F(CraftedMapFile, EveryTruncationIsRefused) {
  // Every prefix of the payload, so every section boundary (and every point inside one).
  for (size_t keep = 0; keep < payload_.size(); ++keep) {
    const std::string file = FileAround(payload_.substr(0, keep));
    const ParseOutcome r = Parse(file);
    ExpectRefused(r, "payload cut at " + std::to_string(keep));
    EXPECT_TRUE(Contains(r.error, "corrupted")) << keep << ": " << r.error;
    ASSERT_LE(r.peak_bytes, AllocationBound(file)) << "payload cut at " << keep;
  }
}

TEST_F(CraftedMapFile, TrailingBytesInsideThePayloadAreRefused) {
  const ParseOutcome r = Parse(FileAround(payload_ + "x"));
  ExpectRefused(r, "one byte more");
  EXPECT_TRUE(Contains(r.error, "1 bytes after")) << r.error;
}

TEST_F(CraftedMapFile, HugeCountsAtEveryOffsetAreRefusedBeforeAllocating) {
  // A count written over every offset hits each length prefix of the file (and lands in
  // numbers elsewhere, which may load or be refused by the content checks).
  for (uint64_t count : {uint64_t(50'000'000), uint64_t(1) << 32, ~uint64_t(0)}) {
    for (size_t at = 0; at + 8 <= payload_.size(); ++at) {
      std::string payload = payload_;
      std::memcpy(payload.data() + at, &count, 8);
      const std::string file = FileAround(payload);
      const ParseOutcome r = Parse(file);
      if (!r.loaded) {
        EXPECT_TRUE(Contains(r.error, kCraftedName)) << at << ": " << r.error;
      }
      ASSERT_LE(r.peak_bytes, AllocationBound(file)) << "count " << count << " at " << at << ": " << r.error;
    }
  }
}

TEST_F(CraftedMapFile, FlippedBytesWithARecomputedChecksumNeverCrash) {
  std::mt19937 rng(12);
  for (int trial = 0; trial < 4000; ++trial) {
    std::string payload = payload_;
    for (int flips = 1 + trial % 3; flips > 0; --flips) {
      const size_t at = rng() % payload.size();
      payload[at] = trial % 2 ? char(rng()) : char(payload[at] ^ (1 << (rng() % 8)));
    }
    const std::string file = FileAround(payload);
    const ParseOutcome r = Parse(file);
    if (!r.loaded) {
      EXPECT_TRUE(Contains(r.error, kCraftedName)) << "trial " << trial << ": " << r.error;
    }
    ASSERT_LE(r.peak_bytes, AllocationBound(file)) << "trial " << trial;
  }
}

// A map of about the size of the one in the report (fr1_rpy: ~290 KB).
MapData MediumMap() {
  MapData map = MakeMap(9);
  const KeyframeData model = map.keyframes[0];
  map.keyframes.clear();
  for (int k = 0; k < 180; ++k) {
    KeyframeData kf = model;
    kf.id = k;
    map.keyframes.push_back(kf);
  }
  return map;
}

TEST(CraftedMapCounts, FiftyMillionKeyframesIsRefusedAtOnce) {
  // The report's case: a header claiming 50 M keyframes took 17 s and 11 GB before the
  // reader ran out of bytes.
  const MapData map = MediumMap();
  std::string payload = PayloadOf(map);
  const size_t at = KeyframeCountOffset(map);
  uint64_t stored = 0;
  std::memcpy(&stored, payload.data() + at, 8);
  ASSERT_EQ(stored, map.keyframes.size()) << "the keyframe count is not where the format puts it";
  const uint64_t claimed = 50'000'000;
  std::memcpy(payload.data() + at, &claimed, 8);
  const std::string file = FileAround(payload);
  const ParseOutcome r = Parse(file);
  ExpectRefused(r, "50 M keyframes");
  EXPECT_TRUE(Contains(r.error, "keyframes")) << r.error;
  EXPECT_TRUE(Contains(r.error, "50000000")) << r.error;
  EXPECT_LE(r.peak_bytes, 64 << 10) << "refused before the list is allocated";
  std::printf("50 M keyframes in a %zu-byte map: refused in %.3f ms, %lld heap bytes at most\n", file.size(),
              1e3 * r.seconds, static_cast<long long>(r.peak_bytes));
  if (test::TimingAssertsEnabled()) {
    EXPECT_LT(r.seconds, 1.0);
  }

  // The same file through `voom render` and `voom export`: exit 1, the file named, and
  // the process stays small (peak RSS of the child, not a wall-clock bound).
  const std::string dir = test::TempDir("crafted");
  const std::string path = dir + "/kf50m.voom";
  WriteBytes(path, file);
  for (const std::string& args : {"render --map " + path + " --out " + dir + "/snap.png",
                                  "export --map " + path + " --out " + dir + "/out --what sparse --quiet"}) {
    const auto result = test::RunVoom(args);
    EXPECT_EQ(result.exit_code, 1) << args << "\n" << result.output;
    EXPECT_TRUE(Contains(result.output, path)) << result.output;
    EXPECT_TRUE(Contains(result.output, "50000000")) << result.output;
  }
  rusage children{};
  getrusage(RUSAGE_CHILDREN, &children);
  // Under ASan a child's RSS includes its shadow memory and the freed-memory quarantine
  // (216 MB measured): the bound is 3x there, still far below the 11 GB of the report.
  const long max_rss_kb = (test::kAddressSanitizer ? 3 : 1) * 200 * 1024;
  EXPECT_LT(children.ru_maxrss, max_rss_kb) << "peak RSS of a child in KB";
  EXPECT_FALSE(fs::exists(dir + "/snap.png"));
}

TEST(CraftedMapCounts, LongStringsAreRefused) {
  MapData map = MakeMap(3);
  std::string payload = PayloadOf(map);
  const size_t at = KeyframeCountOffset(map) - 8 - map.sequence_dir.size();  // the sequence folder's length
  const uint64_t claimed = 1 << 20;
  std::memcpy(payload.data() + at, &claimed, 8);
  const ParseOutcome r = Parse(FileAround(payload));
  ExpectRefused(r, "1 MB path");
  EXPECT_TRUE(Contains(r.error, "4096")) << r.error;
}

// --- Contents: what no reader can use is refused naming the file ------------------

std::string SavedErrorOf(const MapData& map) {
  const std::string path = test::TempDir("contents") + "/map.voom";
  SaveMapFile(path, map);
  const std::string msg = LoadErrorOf(path);
  EXPECT_TRUE(Contains(msg, path)) << msg;
  return msg;
}

TEST(MapFileContents, TheCameraIsCheckedLikeACameraFile) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    std::function<void(PinholeCamera&)> spoil;
    const char* key;
  };
  for (const Case& c : std::vector<Case>{{[](PinholeCamera& k) { k.fx = 0; }, "Camera.fx"},
                                         {[&](PinholeCamera& k) { k.cy = nan; }, "Camera.cy"},
                                         {[&](PinholeCamera& k) { k.k2 = nan; }, "Camera.k1/k2/p1/p2/k3"},
                                         {[](PinholeCamera& k) { k.width = 2147483647; }, "Camera.width"},
                                         {[](PinholeCamera& k) { k.height = -1; }, "Camera.height"}}) {
    MapData map = MakeMap(1);
    c.spoil(map.camera);
    const std::string msg = SavedErrorOf(map);
    EXPECT_TRUE(Contains(msg, c.key)) << msg;
    EXPECT_TRUE(Contains(msg, "the map's camera")) << msg;
  }
}

TEST(MapFileContents, UnusableValuesAreRefusedNamingTheEntry) {
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::function<void(MapData&)> spoil;
    const char* expect;
  };
  const std::vector<Case> cases = {
      {[](MapData& m) { m.depth_map_factor = 0; }, "DepthMapFactor"},
      {[&](MapData& m) { m.bf = inf; }, "Camera.bf"},
      {[&](MapData& m) { m.keyframes[1].timestamp = inf; }, "keyframe 13 (entry 1): timestamp"},
      {[&](MapData& m) { m.keyframes[2].world_from_cam = Rigid3(Eigen::Quaterniond::Identity(), {inf, 0, 0}); },
       "keyframe 23 (entry 2): pose is not finite"},
      {[](MapData& m) { m.keyframes[0].descriptors.pop_back(); }, "keyframe 3 (entry 0): 20 keypoints but 19 descriptors"},
      {[](MapData& m) { m.keyframes[0].keypoint_point_ids.push_back(1); }, "21 map point ids"},
      {[&](MapData& m) { m.keyframes[3].keypoints[4].v = float(inf); }, "keyframe 33 (entry 3): a keypoint"},
      {[&](MapData& m) { m.points[5].normal.y() = inf; }, "map point 1005 (entry 5)"},
      {[](MapData& m) { m.covisibility[1].weight = -3; }, "covisibility edge 13-23: negative weight -3"},
      {[](MapData& m) { m.objects[1].axes.z() = 0; }, "object 8 (entry 1): centre, axes"},
      {[](MapData& m) { m.objects[2].rotation.coeffs().setZero(); }, "object 9 (entry 2)"},
      {[&](MapData& m) { m.objects[0].observations[1].ellipse[2] = inf; }, "object 7 (entry 0): an observation"},
      {[&](MapData& m) { m.frames[4].world_from_cam = Rigid3(Eigen::Quaterniond::Identity(), {0, inf, 0}); },
       "tracked frame 4: timestamp or pose"},
  };
  for (const Case& c : cases) {
    MapData map = MakeMap(2);
    c.spoil(map);
    const std::string msg = SavedErrorOf(map);
    EXPECT_TRUE(Contains(msg, c.expect)) << msg;
  }
}

// Inputs bench/fuzz.sh found (tests/map/fuzz_regressions/; the UB they showed is seen
// by a sanitizer build): each loads or is an InputError naming the file, never anything else.
TEST(MapFileFuzzRegressions, EachLoadsOrIsAnInputError) {
  const std::string dir = test::SourceDir() + "/tests/map/fuzz_regressions";
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    ++files;
    const std::string path = entry.path().string();
    try {
      LoadMapFile(path);
    } catch (const InputError& e) {
      EXPECT_TRUE(Contains(e.what(), path)) << e.what();
    }
  }
  EXPECT_GT(files, 0u);
}

}  // namespace
}  // namespace voom
