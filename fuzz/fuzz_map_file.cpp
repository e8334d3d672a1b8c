// libFuzzer target: the map file reader (header, bounded cereal payload, content checks),
// in memory. The fuzzer's mutations would almost never keep the FNV-1a checksum right, so
// the target rewrites the header's size and checksum to match the mutated payload: what
// is fuzzed is the parser behind the checksum, i.e. crafted files.
#include <cstdlib>
#include <cstring>
#include <string>

#include "voom/core/error.h"
#include "voom/map/map_data.h"

namespace {
uint64_t Fnv1a(const char* data, size_t size) {
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < size; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 1099511628211ull;
  }
  return h;
}
constexpr size_t kHeader = 8 + 4 + 8 + 8;  // magic, version, payload size, checksum

// VOOM_FUZZ_WRITE_SEEDS=DIR: write small valid maps into DIR (fuzz.sh's seeds) and exit.
// fr1's camera, a few keyframes, points, edges and an object: every section present.
void WriteSeeds(const std::string& dir) {
  voom::MapData map;
  map.camera.fx = 517.3;
  map.camera.fy = 516.5;
  map.camera.cx = 318.6;
  map.camera.cy = 255.3;
  map.camera.k1 = 0.26;
  map.camera.width = 640;
  map.camera.height = 480;
  map.sequence_dir = "/data/seq";
  for (int k = 0; k < 3; ++k) {
    voom::KeyframeData kf;
    kf.id = k;
    kf.timestamp = 1305031229.5 + k;
    kf.rgb_path = "rgb/" + std::to_string(k) + ".png";
    kf.depth_path = "depth/" + std::to_string(k) + ".png";
    for (int i = 0; i < 2 + k; ++i) {
      kf.keypoints.push_back({float(10 * i), float(5 * i), i % 2, 30.0f, 1.5f, -1.0f});
      kf.descriptors.push_back({});
      kf.keypoint_point_ids.push_back(i % 2 ? 100 + i : -1);
    }
    kf.parent_id = k - 1;
    map.keyframes.push_back(kf);
  }
  for (int i = 0; i < 3; ++i) {
    voom::MapPointData p;
    p.id = 100 + i;
    p.position = {0.1 * i, 0.2, 1.0};
    p.observations.push_back({i, 0});
    p.object_id = i == 0 ? 7 : -1;
    map.points.push_back(p);
  }
  map.covisibility = {{0, 1, 15}, {1, 2, 20}};
  map.object_covisibility = {{0, 2, 1}};
  voom::ObjectData object;
  object.id = 7;
  object.category = 41;
  object.axes = {0.05, 0.05, 0.1};
  object.observations.push_back({0, 41, 0.9, {320, 240, 30, 20, 0.1}, {290, 220, 350, 260}});
  object.map_point_ids = {100};
  map.objects.push_back(object);
  voom::SaveMapFile(dir + "/small.voom", map);
  map.objects.clear();
  map.points.resize(1);
  voom::SaveMapFile(dir + "/smaller.voom", map);
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("VOOM_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  if (bytes.size() >= kHeader) {
    const uint64_t payload_size = bytes.size() - kHeader;
    const uint64_t checksum = Fnv1a(bytes.data() + kHeader, payload_size);
    std::memcpy(bytes.data() + 12, &payload_size, 8);
    std::memcpy(bytes.data() + 20, &checksum, 8);
  }
  try {
    voom::ParseMapFile(bytes, "fuzz.voom");
  } catch (const voom::Error&) {
  }
  return 0;
}
