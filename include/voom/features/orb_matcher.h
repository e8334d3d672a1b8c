#pragma once
// ORB matching on plain inputs (no map types): Hamming distance, projection search,
// brute-force descriptor search, epipolar search for triangulation, and the ORB-SLAM2
// helpers (predicted scale level, rotation-consistency histogram).
//
// Conventions shared by every search:
// - distances are Hamming distances of 256-bit descriptors (0..256), a match needs
//   distance <= max_distance;
// - the ratio test keeps a match when best <= ratio * second_best (ratio >= 1: off);
// - each target keypoint is given to at most one source (the one with the lowest
//   distance; ties go to the lower source index);
// - the rotation check (ORB-SLAM2) histograms the angle differences of the matches into
//   `rotation_bins` bins over 360 degrees and keeps the matches in the three fullest bins
//   (the second and third only when they hold >= 10% of the first).
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/core/descriptor.h"
#include "voom/core/rigid3.h"
#include "voom/features/frame_features.h"

namespace voom {

namespace internal {
#if defined(__POPCNT__) || defined(__ARM_NEON) || defined(__aarch64__)
constexpr bool kHasHardwarePopcount = true;
#else
constexpr bool kHasHardwarePopcount = false;
#endif
// Bit count of x by the SWAR reduction, used when the compiler may not emit POPCNT
// (portable builds target baseline x86-64). Sums 4 words before the final multiply.
inline int PopcountSum4(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
#if defined(__POPCNT__) || defined(__ARM_NEON) || defined(__aarch64__)
  return __builtin_popcountll(a) + __builtin_popcountll(b) + __builtin_popcountll(c) + __builtin_popcountll(d);
#else
  constexpr uint64_t m1 = 0x5555555555555555ULL, m2 = 0x3333333333333333ULL, m4 = 0x0f0f0f0f0f0f0f0fULL;
  auto nibbles = [&](uint64_t x) {
    x -= (x >> 1) & m1;
    x = (x & m2) + ((x >> 2) & m2);
    return (x + (x >> 4)) & m4;  // each byte holds its bit count (<= 8)
  };
  // Four words of byte counts <= 8 sum to <= 32 per byte; the total (<= 256) needs
  // 16-bit lanes before the final horizontal sum.
  const uint64_t bytes = nibbles(a) + nibbles(b) + nibbles(c) + nibbles(d);
  constexpr uint64_t m8 = 0x00ff00ff00ff00ffULL;
  const uint64_t shorts = (bytes & m8) + ((bytes >> 8) & m8);
  return static_cast<int>((shorts * 0x0001000100010001ULL) >> 48);
#endif
}
}  // namespace internal

// Hamming distance between two 256-bit descriptors.
inline int HammingDistance(const Descriptor& a, const Descriptor& b) {
  uint64_t x[4], y[4];
  std::memcpy(x, a.data(), 32);
  std::memcpy(y, b.data(), 32);
  return internal::PopcountSum4(x[0] ^ y[0], x[1] ^ y[1], x[2] ^ y[2], x[3] ^ y[3]);
}

// Level at which a point at `distance` (m) is expected to be detected, given the
// largest distance at which it stays scale-invariant (ORB-SLAM2 MapPoint::PredictScale):
//   level = ceil(log(max_distance / distance) / log(scale)), clamped to [0, levels - 1].
// max_distance = distance at creation * scale^level at creation.
int PredictScaleLevel(float distance, float max_distance, const ScalePyramid& scales);

// Rotation-consistency filter: given the angle difference (degrees) of each match,
// returns which matches fall in the three dominant bins (see the header comment).
std::vector<bool> RotationConsistent(const std::vector<float>& angle_differences, int bins = 30);

// ------------------------------------------------------------------ projection search
// One point projected into the frame (e.g. a map point of the last frame or the local
// map, predicted with the current pose estimate).
struct ProjectionCandidate {
  float u = 0, v = 0;       // predicted undistorted pixel
  bool has_right = false;   // check the virtual stereo coordinate
  float u_right = 0;        // predicted u - bf / z (with has_right)
  int level = 0;            // predicted pyramid level: the window is radius_factor * scale^level
  float radius_factor = 1;  // ORB-SLAM2's th (and viewing-angle factor), pixels at level 0
  int min_level = -1;       // keypoint octaves searched; -1 = no lower limit
  int max_level = -1;       // -1 = no upper limit
  float angle = -1;         // reference keypoint angle (deg) for the rotation check; < 0 = none
  Descriptor descriptor{};
};

// ORB-SLAM2's level window for frame-to-frame matching of a point seen at `last_level`
// in the last frame. `forward_motion` is the current camera's displacement along the
// last camera's optical axis (z of the current camera centre in the last camera, metres);
// moving forward by more than the virtual stereo baseline (bf / fx) the point appears
// larger, so it is searched at last_level and coarser; moving back by as much it appears
// smaller (last_level and finer); otherwise at last_level +- 1.
void SetFrameToFrameLevels(ProjectionCandidate* candidate, int last_level, double forward_motion, double baseline);

struct ProjectionSearchOptions {
  int max_distance = 100;  // Tracking.matchThHigh
  float ratio = 1.0f;      // best/second ratio; >= 1 = off
  // ORB-SLAM2's local-map rule: apply the ratio only when best and second best are at
  // the same level (a second best at another level is a different scale of the structure).
  bool ratio_same_level_only = false;
  bool check_orientation = false;
  int rotation_bins = 30;

  // Frame-to-frame (motion model / last frame): TH_HIGH, ratio 0.9, rotation check.
  static ProjectionSearchOptions FrameToFrame(const TrackingOptions& t);
  // Local map: TH_HIGH, ratio 0.8 at equal levels only, no rotation check (the map point
  // descriptor has no single reference angle).
  static ProjectionSearchOptions LocalMap(const TrackingOptions& t);
};

// Matches candidates to keypoints of `frame` inside their windows (FeaturesInArea),
// skipping keypoints with (*keypoint_taken)[i] set. A keypoint with depth must agree
// with a candidate's u_right within the window radius. Returns, per candidate, the
// keypoint index or -1.
std::vector<int> SearchByProjection(const FrameFeatures& frame, const std::vector<ProjectionCandidate>& candidates,
                                    const ProjectionSearchOptions& options,
                                    const std::vector<bool>* keypoint_taken = nullptr);

// Window factor ORB-SLAM2 uses for local map points: wider when seen obliquely.
inline float RadiusByViewingCos(float view_cos) { return view_cos > 0.998f ? 2.5f : 4.0f; }

// The most representative of several descriptors of one point (ORB-SLAM2
// MapPoint::ComputeDistinctiveDescriptors): the one with the least median Hamming
// distance to the others. Returns its index, -1 for an empty input.
int MostDistinctiveDescriptor(const std::vector<Descriptor>& descriptors);

// ------------------------------------------------------------------ descriptor search
struct DescriptorSearchOptions {
  int max_distance = 50;  // Tracking.matchThLow
  float ratio = 0.75f;    // ORB-SLAM2 uses 0.7 (reference keyframe) and 0.75 (relocalisation)
  bool check_orientation = true;
  int rotation_bins = 30;
};

// Brute force: for every query descriptor the nearest train descriptor (ratio test,
// threshold, one query per train descriptor, rotation check). Angles (degrees) may be
// empty to skip the rotation check; masks (nullptr = all) select usable entries.
// Returns, per query, the train index or -1.
std::vector<int> SearchByDescriptor(const std::vector<Descriptor>& query, const std::vector<float>& query_angles,
                                    const std::vector<Descriptor>& train, const std::vector<float>& train_angles,
                                    const DescriptorSearchOptions& options,
                                    const std::vector<bool>* query_mask = nullptr,
                                    const std::vector<bool>* train_mask = nullptr);
// Same between two frames' keypoints (angles from the keypoints).
std::vector<int> SearchByDescriptor(const FrameFeatures& query, const FrameFeatures& train,
                                    const DescriptorSearchOptions& options,
                                    const std::vector<bool>* query_mask = nullptr,
                                    const std::vector<bool>* train_mask = nullptr);

// Angles of keypoints, for SearchByDescriptor.
std::vector<float> KeypointAngles(const std::vector<cv::KeyPoint>& keypoints);

// ------------------------------------------------------------------ triangulation search
struct TriangulationSearchOptions {
  int max_distance = 50;        // TH_LOW
  float ratio = 0.6f;           // among epipolar-compatible candidates
  bool check_orientation = true;
  int rotation_bins = 30;
  double epipolar_chi2 = 3.84;  // squared line distance < chi2 * sigma^2 of the level (1 DoF, 95%)
  // Without depth in either view, reject keypoints of image 2 closer to the epipole than
  // sqrt(factor * scale of their level) px: their triangulation would be degenerate.
  double epipole_distance2_factor = 100.0;
};

// Pairs (i1, i2) of keypoints of two frames of the same camera consistent with their
// relative pose `cam2_from_cam1` (x_2 = cam2_from_cam1 * x_1): keypoint i2 lies near
// the epipolar line of i1, l2 = F21 x1 with F21 = K^-T [t]x R K^-1. Only keypoints with
// (*available)[i] set (e.g. not yet linked to a map point; nullptr = all) are used.
std::vector<std::pair<int, int>> SearchForTriangulation(const FrameFeatures& frame1, const FrameFeatures& frame2,
                                                        const Rigid3& cam2_from_cam1, const PinholeCamera& camera,
                                                        const TriangulationSearchOptions& options,
                                                        const std::vector<bool>* available1 = nullptr,
                                                        const std::vector<bool>* available2 = nullptr);

}  // namespace voom
