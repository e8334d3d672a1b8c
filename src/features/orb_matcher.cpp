#include "voom/features/orb_matcher.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>

#include <Eigen/Core>

namespace voom {

namespace {

constexpr int kNoDistance = INT_MAX;

// Assigns each target to at most one source: the one with the lowest distance (ties: the
// lower source index). `target_of` and `distance` are per source; losers become -1.
void KeepBestPerTarget(std::vector<int>* target_of, const std::vector<int>& distance, size_t num_targets) {
  std::vector<int> owner(num_targets, -1);
  for (size_t s = 0; s < target_of->size(); ++s) {
    const int t = (*target_of)[s];
    if (t < 0) continue;
    const int o = owner[t];
    if (o < 0) {
      owner[t] = static_cast<int>(s);
    } else if (distance[s] < distance[o]) {
      (*target_of)[o] = -1;
      owner[t] = static_cast<int>(s);
    } else {
      (*target_of)[s] = -1;
    }
  }
}

// Drops the matches whose angle difference is outside the dominant rotation bins.
// angle_of_source(s) < 0 means "no angle": such matches are kept and not counted.
template <class SourceAngle, class TargetAngle>
void ApplyRotationCheck(std::vector<int>* target_of, SourceAngle source_angle, TargetAngle target_angle, int bins) {
  std::vector<int> sources;
  std::vector<float> differences;
  for (size_t s = 0; s < target_of->size(); ++s) {
    const int t = (*target_of)[s];
    if (t < 0) continue;
    const float a = source_angle(s);
    if (a < 0) continue;
    sources.push_back(static_cast<int>(s));
    differences.push_back(a - target_angle(t));
  }
  const std::vector<bool> keep = RotationConsistent(differences, bins);
  for (size_t k = 0; k < sources.size(); ++k) {
    if (!keep[k]) (*target_of)[sources[k]] = -1;
  }
}

bool PassesRatio(int best, int second, float ratio) {
  return ratio >= 1.0f || second == kNoDistance || static_cast<float>(best) <= ratio * static_cast<float>(second);
}

}  // namespace

int PredictScaleLevel(float distance, float max_distance, const ScalePyramid& scales) {
  if (!(distance > 0) || !(max_distance > 0)) return 0;
  const float ratio = max_distance / distance;
  const int level = static_cast<int>(std::ceil(std::log(ratio) / scales.log_scale_factor));
  return std::clamp(level, 0, scales.num_levels - 1);
}

std::vector<bool> RotationConsistent(const std::vector<float>& angle_differences, int bins) {
  std::vector<bool> keep(angle_differences.size(), false);
  if (angle_differences.empty()) return keep;
  bins = std::max(bins, 1);
  const float width = 360.0f / bins;
  std::vector<int> bin_of(angle_differences.size());
  std::vector<int> count(bins, 0);
  for (size_t i = 0; i < angle_differences.size(); ++i) {
    float d = std::fmod(angle_differences[i], 360.0f);
    if (d < 0) d += 360.0f;
    // Bins are centred on multiples of the width so that "no rotation" (differences
    // around 0 and 360) falls in one bin instead of straddling two.
    int b = static_cast<int>(std::lround(d / width));
    if (b >= bins) b -= bins;
    bin_of[i] = b;
    ++count[b];
  }
  int first = -1, second = -1, third = -1;
  for (int b = 0; b < bins; ++b) {
    if (first < 0 || count[b] > count[first]) {
      third = second;
      second = first;
      first = b;
    } else if (second < 0 || count[b] > count[second]) {
      third = second;
      second = b;
    } else if (third < 0 || count[b] > count[third]) {
      third = b;
    }
  }
  // ORB-SLAM2's ComputeThreeMaxima: weak runners-up are noise, not a second rotation.
  const float floor_count = 0.1f * count[first];
  if (second >= 0 && count[second] < floor_count) second = third = -1;
  if (third >= 0 && count[third] < floor_count) third = -1;
  for (size_t i = 0; i < angle_differences.size(); ++i) {
    const int b = bin_of[i];
    keep[i] = (b == first || b == second || b == third) && count[b] > 0;
  }
  return keep;
}

void SetFrameToFrameLevels(ProjectionCandidate* candidate, int last_level, double forward_motion, double baseline) {
  candidate->level = last_level;
  if (forward_motion > baseline) {
    // Closer to the scene: the structure grows, so it is found at a coarser level.
    candidate->min_level = last_level;
    candidate->max_level = -1;
  } else if (-forward_motion > baseline) {
    candidate->min_level = 0;
    candidate->max_level = last_level;
  } else {
    candidate->min_level = last_level - 1;
    candidate->max_level = last_level + 1;
  }
}

int MostDistinctiveDescriptor(const std::vector<Descriptor>& descriptors) {
  const int n = static_cast<int>(descriptors.size());
  if (n == 0) return -1;
  std::vector<int> distances(n * n, 0);
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) distances[i * n + j] = distances[j * n + i] = HammingDistance(descriptors[i], descriptors[j]);
  }
  int best = 0, best_median = kNoDistance;
  std::vector<int> row(n);
  for (int i = 0; i < n; ++i) {
    std::copy(distances.begin() + i * n, distances.begin() + (i + 1) * n, row.begin());
    // Median of the row including the zero self-distance, as ORB-SLAM2.
    std::nth_element(row.begin(), row.begin() + (n - 1) / 2, row.end());
    const int median = row[(n - 1) / 2];
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  return best;
}

ProjectionSearchOptions ProjectionSearchOptions::FrameToFrame(const TrackingOptions& t) {
  ProjectionSearchOptions o;
  o.max_distance = t.match_threshold_high;
  o.ratio = static_cast<float>(t.ratio_frame);
  o.ratio_same_level_only = false;
  o.check_orientation = true;
  return o;
}

ProjectionSearchOptions ProjectionSearchOptions::LocalMap(const TrackingOptions& t) {
  ProjectionSearchOptions o;
  o.max_distance = t.match_threshold_high;
  o.ratio = static_cast<float>(t.ratio_local_map);
  o.ratio_same_level_only = true;
  o.check_orientation = false;
  return o;
}

std::vector<int> SearchByProjection(const FrameFeatures& frame, const std::vector<ProjectionCandidate>& candidates,
                                    const ProjectionSearchOptions& options,
                                    const std::vector<bool>* keypoint_taken) {
  std::vector<int> match(candidates.size(), -1);
  std::vector<int> distance(candidates.size(), kNoDistance);
  std::vector<int> window;
  const int top_level = frame.scales.num_levels - 1;
  for (size_t c = 0; c < candidates.size(); ++c) {
    const ProjectionCandidate& cand = candidates[c];
    const int level = std::clamp(cand.level, 0, std::max(top_level, 0));
    const float radius = cand.radius_factor * (frame.scales.scale_factors.empty() ? 1.0f : frame.scales.scale_factors[level]);
    frame.FeaturesInArea(cand.u, cand.v, radius, cand.min_level, cand.max_level, &window);
    int best = kNoDistance, second = kNoDistance, best_index = -1, best_level = -1, second_level = -1;
    for (int i : window) {
      if (keypoint_taken && (*keypoint_taken)[i]) continue;
      if (cand.has_right && frame.depth[i] > 0 && std::abs(frame.u_right[i] - cand.u_right) > radius) continue;
      const int d = HammingDistance(cand.descriptor, frame.descriptors[i]);
      if (d < best) {
        second = best;
        second_level = best_level;
        best = d;
        best_index = i;
        best_level = frame.keypoints_undistorted[i].octave;
      } else if (d < second) {
        second = d;
        second_level = frame.keypoints_undistorted[i].octave;
      }
    }
    if (best_index < 0 || best > options.max_distance) continue;
    const bool apply_ratio = !options.ratio_same_level_only || best_level == second_level;
    if (apply_ratio && !PassesRatio(best, second, options.ratio)) continue;
    match[c] = best_index;
    distance[c] = best;
  }
  KeepBestPerTarget(&match, distance, frame.size());
  if (options.check_orientation) {
    ApplyRotationCheck(
        &match, [&](size_t c) { return candidates[c].angle; },
        [&](int i) { return frame.keypoints_undistorted[i].angle; }, options.rotation_bins);
  }
  return match;
}

namespace {

using Words = std::array<uint64_t, 4>;

// The selected descriptors as 4 words each, contiguous, so the brute-force loop streams
// memory and skips unusable entries.
std::vector<Words> PackDescriptors(const std::vector<Descriptor>& d, const std::vector<int>& selected) {
  std::vector<Words> packed(selected.size());
  for (size_t k = 0; k < selected.size(); ++k) std::memcpy(packed[k].data(), d[selected[k]].data(), 32);
  return packed;
}

inline int Distance(const Words& a, const Words& b) {
  return internal::PopcountSum4(a[0] ^ b[0], a[1] ^ b[1], a[2] ^ b[2], a[3] ^ b[3]);
}

// Distances from one descriptor to many, the inner loop of every brute-force search.
// Portable builds cannot assume the POPCNT instruction, so on x86-64 a second copy of
// the loop is compiled for it and chosen at run time.
template <bool kHardwarePopcount>
__attribute__((always_inline)) inline void DistanceRowKernel(const Words& q, const Words* train, size_t n, int* out) {
  for (size_t k = 0; k < n; ++k) {
    const Words& t = train[k];
    if constexpr (kHardwarePopcount) {
      out[k] = __builtin_popcountll(q[0] ^ t[0]) + __builtin_popcountll(q[1] ^ t[1]) +
               __builtin_popcountll(q[2] ^ t[2]) + __builtin_popcountll(q[3] ^ t[3]);
    } else {
      out[k] = Distance(q, t);
    }
  }
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__POPCNT__)
__attribute__((target("popcnt"))) void DistanceRowPopcnt(const Words& q, const Words* train, size_t n, int* out) {
  DistanceRowKernel<true>(q, train, n, out);
}
void DistanceRowPortable(const Words& q, const Words* train, size_t n, int* out) {
  DistanceRowKernel<false>(q, train, n, out);
}
void DistanceRow(const Words& q, const Words* train, size_t n, int* out) {
  static const bool has_popcnt = __builtin_cpu_supports("popcnt");
  if (has_popcnt) {
    DistanceRowPopcnt(q, train, n, out);
  } else {
    DistanceRowPortable(q, train, n, out);
  }
}
#else
void DistanceRow(const Words& q, const Words* train, size_t n, int* out) {
  DistanceRowKernel<internal::kHasHardwarePopcount>(q, train, n, out);
}
#endif

}  // namespace

std::vector<float> KeypointAngles(const std::vector<cv::KeyPoint>& keypoints) {
  std::vector<float> angles(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) angles[i] = keypoints[i].angle;
  return angles;
}

std::vector<int> SearchByDescriptor(const std::vector<Descriptor>& query, const std::vector<float>& query_angles,
                                    const std::vector<Descriptor>& train, const std::vector<float>& train_angles,
                                    const DescriptorSearchOptions& options, const std::vector<bool>* query_mask,
                                    const std::vector<bool>* train_mask) {
  std::vector<int> match(query.size(), -1);
  std::vector<int> distance(query.size(), kNoDistance);
  std::vector<int> usable;
  usable.reserve(train.size());
  for (size_t t = 0; t < train.size(); ++t) {
    if (!train_mask || (*train_mask)[t]) usable.push_back(static_cast<int>(t));
  }
  const std::vector<Words> usable_train = PackDescriptors(train, usable);

  std::vector<int> row(usable_train.size());
  for (size_t q = 0; q < query.size(); ++q) {
    if (query_mask && !(*query_mask)[q]) continue;
    Words qd;
    std::memcpy(qd.data(), query[q].data(), 32);
    DistanceRow(qd, usable_train.data(), usable_train.size(), row.data());
    int best = kNoDistance, second = kNoDistance, best_k = -1;
    for (size_t k = 0; k < usable_train.size(); ++k) {
      const int d = row[k];
      if (d < best) {
        second = best;
        best = d;
        best_k = static_cast<int>(k);
      } else if (d < second) {
        second = d;
      }
    }
    if (best_k < 0 || best > options.max_distance || !PassesRatio(best, second, options.ratio)) continue;
    match[q] = usable[best_k];
    distance[q] = best;
  }
  KeepBestPerTarget(&match, distance, train.size());
  if (options.check_orientation && !query_angles.empty() && !train_angles.empty()) {
    ApplyRotationCheck(
        &match, [&](size_t q) { return query_angles[q]; }, [&](int t) { return train_angles[t]; },
        options.rotation_bins);
  }
  return match;
}

std::vector<int> SearchByDescriptor(const FrameFeatures& query, const FrameFeatures& train,
                                    const DescriptorSearchOptions& options, const std::vector<bool>* query_mask,
                                    const std::vector<bool>* train_mask) {
  return SearchByDescriptor(query.descriptors, KeypointAngles(query.keypoints_undistorted), train.descriptors,
                            KeypointAngles(train.keypoints_undistorted), options, query_mask, train_mask);
}

std::vector<std::pair<int, int>> SearchForTriangulation(const FrameFeatures& frame1, const FrameFeatures& frame2,
                                                        const Rigid3& cam2_from_cam1, const PinholeCamera& camera,
                                                        const TriangulationSearchOptions& options,
                                                        const std::vector<bool>* available1,
                                                        const std::vector<bool>* available2) {
  // F21 = K^-T [t]x R K^-1 maps a pixel of image 1 to its epipolar line in image 2.
  const Eigen::Matrix3d R = cam2_from_cam1.RotationMatrix();
  const Eigen::Vector3d t = cam2_from_cam1.translation();
  Eigen::Matrix3d t_cross;
  t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Matrix3d K_inv = camera.K().inverse();
  const Eigen::Matrix3d F = K_inv.transpose() * t_cross * R * K_inv;
  const Eigen::Matrix3f F21 = F.cast<float>();

  // Epipole: the projection of camera 1's centre (t in camera 2) into image 2.
  const bool has_epipole = t.z() > 1e-9 * std::max(t.norm(), 1e-12);
  const float ex = has_epipole ? static_cast<float>(camera.fx * t.x() / t.z() + camera.cx) : 0.0f;
  const float ey = has_epipole ? static_cast<float>(camera.fy * t.y() / t.z() + camera.cy) : 0.0f;

  std::vector<int> usable2;
  for (size_t i = 0; i < frame2.size(); ++i) {
    if (!available2 || (*available2)[i]) usable2.push_back(static_cast<int>(i));
  }
  const std::vector<Words> packed2 = PackDescriptors(frame2.descriptors, usable2);
  std::vector<int> row(usable2.size());
  const float chi2 = static_cast<float>(options.epipolar_chi2);
  const float epipole_factor = static_cast<float>(options.epipole_distance2_factor);

  // A candidate farther than max_distance / ratio can neither be the match nor make the
  // ratio test fail (as second best), so it skips the geometric test.
  const int relevant = options.ratio < 1.0f && options.ratio > 0.0f
                           ? static_cast<int>(std::floor(options.max_distance / options.ratio))
                           : options.max_distance;
  std::vector<int> match(frame1.size(), -1), distance(frame1.size(), kNoDistance);
  for (size_t i1 = 0; i1 < frame1.size(); ++i1) {
    if (available1 && !(*available1)[i1]) continue;
    const cv::KeyPoint& kp1 = frame1.keypoints_undistorted[i1];
    const Eigen::Vector3f line = F21 * Eigen::Vector3f(kp1.pt.x, kp1.pt.y, 1.0f);
    const float norm2 = line.x() * line.x() + line.y() * line.y();
    if (!(norm2 > 0)) continue;
    const bool stereo1 = frame1.depth[i1] > 0;
    Words q;
    std::memcpy(q.data(), frame1.descriptors[i1].data(), 32);
    DistanceRow(q, packed2.data(), packed2.size(), row.data());
    int best = kNoDistance, second = kNoDistance, best_i2 = -1;
    for (size_t k = 0; k < usable2.size(); ++k) {
      const int d = row[k];
      const int i2 = usable2[k];
      // A candidate that cannot become best or second needs no geometric test.
      if (d >= second || d > relevant) continue;
      const cv::KeyPoint& kp2 = frame2.keypoints_undistorted[i2];
      const int level2 = kp2.octave;
      if (!stereo1 && frame2.depth[i2] <= 0 && has_epipole) {
        const float dx = ex - kp2.pt.x, dy = ey - kp2.pt.y;
        if (dx * dx + dy * dy < epipole_factor * frame2.scales.scale_factors[level2]) continue;
      }
      const float num = line.x() * kp2.pt.x + line.y() * kp2.pt.y + line.z();
      if (num * num / norm2 >= chi2 * frame2.scales.level_sigma2[level2]) continue;
      if (d < best) {
        second = best;
        best = d;
        best_i2 = i2;
      } else {
        second = d;
      }
    }
    if (best_i2 < 0 || best > options.max_distance || !PassesRatio(best, second, options.ratio)) continue;
    match[i1] = best_i2;
    distance[i1] = best;
  }
  KeepBestPerTarget(&match, distance, frame2.size());
  if (options.check_orientation) {
    ApplyRotationCheck(
        &match, [&](size_t i) { return frame1.keypoints_undistorted[i].angle; },
        [&](int i) { return frame2.keypoints_undistorted[i].angle; }, options.rotation_bins);
  }
  std::vector<std::pair<int, int>> pairs;
  for (size_t i1 = 0; i1 < match.size(); ++i1) {
    if (match[i1] >= 0) pairs.emplace_back(static_cast<int>(i1), match[i1]);
  }
  return pairs;
}

}  // namespace voom
