#include "voom/features/orb_extractor.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>
#include <ctime>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "orb_pattern.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"

namespace voom {

namespace {
// CPU time of this process: on a loaded machine the wall time of a stage mostly measures
// the other processes; this is what the extraction itself costs. Process-wide rather than
// per thread because OpenCV's resize and blur may run on its worker threads (so other
// busy threads of the process inflate it).
double ProcessCpuMilliseconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}
}  // namespace

ScalePyramid ScalePyramid::Make(int num_levels, double scale_factor) {
  ScalePyramid s;
  s.num_levels = num_levels;
  s.scale_factor = static_cast<float>(scale_factor);
  s.log_scale_factor = static_cast<float>(std::log(scale_factor));
  s.scale_factors.resize(num_levels);
  s.inv_scale_factors.resize(num_levels);
  s.level_sigma2.resize(num_levels);
  s.inv_level_sigma2.resize(num_levels);
  double scale = 1.0;
  for (int l = 0; l < num_levels; ++l) {
    s.scale_factors[l] = static_cast<float>(scale);
    s.inv_scale_factors[l] = static_cast<float>(1.0 / scale);
    s.level_sigma2[l] = static_cast<float>(scale * scale);
    s.inv_level_sigma2[l] = static_cast<float>(1.0 / (scale * scale));
    scale *= scale_factor;
  }
  return s;
}

std::vector<int> FeaturesPerLevel(int total, int num_levels, double scale_factor) {
  // Level l covers 1/scale^(2l) of the area, but ORB-SLAM2 gives it a share proportional
  // to 1/scale^l (its perimeter-like extent), which keeps enough coarse features.
  std::vector<int> per_level(num_levels, 0);
  const double factor = 1.0 / scale_factor;
  double desired = total * (1.0 - factor) / (1.0 - std::pow(factor, num_levels));
  int sum = 0;
  for (int l = 0; l < num_levels - 1; ++l) {
    per_level[l] = static_cast<int>(std::lround(desired));
    sum += per_level[l];
    desired *= factor;
  }
  per_level[num_levels - 1] = std::max(total - sum, 0);
  return per_level;
}

namespace {

// Half-width of each row of the radius-15 orientation disc, made symmetric under
// transposition so that the centroid of a rotated patch rotates with it.
std::array<int, kOrbHalfPatchSize + 1> MakeDiscRows() {
  constexpr int r = kOrbHalfPatchSize;
  std::array<int, r + 1> rows{};
  const int vmax = static_cast<int>(std::floor(r * std::sqrt(2.0) / 2 + 1));
  const int vmin = static_cast<int>(std::ceil(r * std::sqrt(2.0) / 2));
  for (int v = 0; v <= vmax && v <= r; ++v) rows[v] = static_cast<int>(std::lround(std::sqrt(double(r * r - v * v))));
  // Beyond 45 degrees take the rows from the columns: row v reaches as far as the
  // last column u whose half-height is >= v.
  std::array<int, r + 1> from_columns = rows;
  for (int v = r; v >= vmin; --v) {
    int u = 0;
    while (u + 1 <= vmax && rows[u + 1] >= v) ++u;
    from_columns[v] = u;
  }
  return from_columns;
}

const std::array<int, kOrbHalfPatchSize + 1>& DiscRows() {
  static const std::array<int, kOrbHalfPatchSize + 1> rows = MakeDiscRows();
  return rows;
}

}  // namespace

float OrbOrientation(const cv::Mat& image, cv::Point pixel) {
  const auto& rows = DiscRows();
  const uchar* center = image.ptr<uchar>(pixel.y) + pixel.x;
  const int step = static_cast<int>(image.step1());
  int m01 = 0, m10 = 0;
  for (int u = -kOrbHalfPatchSize; u <= kOrbHalfPatchSize; ++u) m10 += u * center[u];
  // Rows +v and -v together: their difference weighs m01, their sum m10.
  for (int v = 1; v <= kOrbHalfPatchSize; ++v) {
    int row_difference = 0;
    const int d = rows[v];
    const uchar* below = center + v * step;
    const uchar* above = center - v * step;
    for (int u = -d; u <= d; ++u) {
      const int plus = below[u], minus = above[u];
      row_difference += plus - minus;
      m10 += u * (plus + minus);
    }
    m01 += v * row_difference;
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

namespace {

// The pattern as floats, split into first and second points of each test, for the
// vectorised steering below.
struct SplitPattern {
  alignas(16) float x1[256], y1[256], x2[256], y2[256];
  SplitPattern() {
    for (int i = 0; i < 256; ++i) {
      x1[i] = static_cast<float>(internal::kOrbPattern[4 * i + 0]);
      y1[i] = static_cast<float>(internal::kOrbPattern[4 * i + 1]);
      x2[i] = static_cast<float>(internal::kOrbPattern[4 * i + 2]);
      y2[i] = static_cast<float>(internal::kOrbPattern[4 * i + 3]);
    }
  }
};

const SplitPattern& Pattern() {
  static const SplitPattern pattern;
  return pattern;
}

}  // namespace

Descriptor OrbDescriptor(const cv::Mat& blurred, cv::Point pixel, float angle_deg) {
  // Same float arithmetic as OpenCV (x' = x cos - y sin, y' = x sin + y cos, rounded to
  // nearest even) so that descriptors are bit-compatible.
  const float angle = angle_deg * static_cast<float>(CV_PI / 180.0);
  const float a = std::cos(angle), b = std::sin(angle);
  const uchar* center = blurred.ptr<uchar>(pixel.y) + pixel.x;
  const int step = static_cast<int>(blurred.step);
  const SplitPattern& p = Pattern();
  alignas(16) uint8_t first[256], second[256];
#if defined(__SSE2__)
  // Four tests at a time: steer, round, and form the byte offset in float (exact: the
  // offsets are small integers), then gather the samples.
  const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(b), vstep = _mm_set1_ps(static_cast<float>(step));
  auto offsets = [&](const float* xs, const float* ys, int i) {
    const __m128 x = _mm_load_ps(xs + i), y = _mm_load_ps(ys + i);
    const __m128 rx = _mm_cvtepi32_ps(_mm_cvtps_epi32(_mm_sub_ps(_mm_mul_ps(x, va), _mm_mul_ps(y, vb))));
    const __m128 ry = _mm_cvtepi32_ps(_mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(x, vb), _mm_mul_ps(y, va))));
    return _mm_cvtps_epi32(_mm_add_ps(_mm_mul_ps(ry, vstep), rx));
  };
  for (int i = 0; i < 256; i += 4) {
    alignas(16) int o1[4], o2[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(o1), offsets(p.x1, p.y1, i));
    _mm_store_si128(reinterpret_cast<__m128i*>(o2), offsets(p.x2, p.y2, i));
    for (int k = 0; k < 4; ++k) {
      first[i + k] = center[o1[k]];
      second[i + k] = center[o2[k]];
    }
  }
  // bit = first < second, 16 tests per movemask; bit order matches byte-wise packing
  // (test 8 j + i is bit i of byte j).
  Descriptor d{};
  const __m128i flip = _mm_set1_epi8(static_cast<char>(0x80));  // unsigned compare via signed
  for (int i = 0; i < 256; i += 16) {
    const __m128i f = _mm_xor_si128(_mm_load_si128(reinterpret_cast<const __m128i*>(first + i)), flip);
    const __m128i s = _mm_xor_si128(_mm_load_si128(reinterpret_cast<const __m128i*>(second + i)), flip);
    const int mask = _mm_movemask_epi8(_mm_cmplt_epi8(f, s));
    d[i / 8] = static_cast<uint8_t>(mask & 0xff);
    d[i / 8 + 1] = static_cast<uint8_t>(mask >> 8);
  }
  return d;
#else
  for (int i = 0; i < 256; ++i) {
    first[i] = center[cvRound(p.x1[i] * b + p.y1[i] * a) * step + cvRound(p.x1[i] * a - p.y1[i] * b)];
    second[i] = center[cvRound(p.x2[i] * b + p.y2[i] * a) * step + cvRound(p.x2[i] * a - p.y2[i] * b)];
  }
  Descriptor d{};
  for (int i = 0; i < 256; ++i) d[i / 8] |= static_cast<uint8_t>((first[i] < second[i]) << (i % 8));
  return d;
#endif
}

namespace {

struct QuadNode {
  float x0, x1, y0, y1;
  int begin, end;  // range in the index array
  int size() const { return end - begin; }
  // A node narrower than one pixel both ways holds one integer position: its corners are
  // duplicates that no further split separates.
  bool Splittable() const { return size() > 1 && (x1 - x0 >= 1.0f || y1 - y0 >= 1.0f); }
};

// Splits `node` into its non-empty quadrants by partitioning its index range in place.
void SplitNode(const QuadNode& node, const std::vector<cv::KeyPoint>& corners, std::vector<int>& index,
               std::vector<QuadNode>* out) {
  const float mx = 0.5f * (node.x0 + node.x1), my = 0.5f * (node.y0 + node.y1);
  int* first = index.data() + node.begin;
  int* last = index.data() + node.end;
  int* mid_y = std::partition(first, last, [&](int i) { return corners[i].pt.y < my; });
  int* mid_top = std::partition(first, mid_y, [&](int i) { return corners[i].pt.x < mx; });
  int* mid_bottom = std::partition(mid_y, last, [&](int i) { return corners[i].pt.x < mx; });
  const int base = node.begin;
  auto offset = [&](int* p) { return base + static_cast<int>(p - first); };
  const QuadNode children[4] = {
      {node.x0, mx, node.y0, my, node.begin, offset(mid_top)},
      {mx, node.x1, node.y0, my, offset(mid_top), offset(mid_y)},
      {node.x0, mx, my, node.y1, offset(mid_y), offset(mid_bottom)},
      {mx, node.x1, my, node.y1, offset(mid_bottom), node.end},
  };
  for (const QuadNode& c : children) {
    if (c.size() > 0) out->push_back(c);
  }
}

}  // namespace

std::vector<int> DistributeQuadtree(const std::vector<cv::KeyPoint>& corners, const cv::Rect2f& region,
                                    int quota) {
  std::vector<int> kept;
  if (corners.empty() || quota <= 0) return kept;
  std::vector<int> index(corners.size());
  std::iota(index.begin(), index.end(), 0);

  // Start from roughly square root nodes (one for a 4:3 image).
  const float w = region.width, h = region.height;
  const int num_roots = std::max(1, static_cast<int>(std::lround(w / std::max(h, 1.0f))));
  const float root_width = w / num_roots;
  auto root_of = [&](int i) {
    const int r = static_cast<int>((corners[i].pt.x - region.x) / root_width);
    return std::clamp(r, 0, num_roots - 1);
  };
  std::stable_sort(index.begin(), index.end(), [&](int a, int b) { return root_of(a) < root_of(b); });
  std::vector<QuadNode> nodes, next;
  for (int r = 0, begin = 0; r < num_roots; ++r) {
    int end = begin;
    while (end < static_cast<int>(index.size()) && root_of(index[end]) == r) ++end;
    if (end > begin) {
      nodes.push_back({region.x + r * root_width, region.x + (r + 1) * root_width, region.y, region.y + h, begin, end});
    }
    begin = end;
  }

  std::vector<int> splittable;
  while (static_cast<int>(nodes.size()) < quota) {
    splittable.clear();
    for (int i = 0; i < static_cast<int>(nodes.size()); ++i) {
      if (nodes[i].Splittable()) splittable.push_back(i);
    }
    if (splittable.empty()) break;
    next.clear();
    if (nodes.size() + 3 * splittable.size() <= static_cast<size_t>(quota)) {
      // Room for a full round: split every node (uniform refinement).
      for (const QuadNode& n : nodes) {
        if (n.Splittable()) {
          SplitNode(n, corners, index, &next);
        } else {
          next.push_back(n);
        }
      }
    } else {
      // Last round: split the most populated nodes first, stop at the quota, so the
      // remaining budget goes where corners are densest.
      std::stable_sort(splittable.begin(), splittable.end(),
                       [&](int a, int b) { return nodes[a].size() > nodes[b].size(); });
      std::vector<char> was_split(nodes.size(), 0);
      size_t count = nodes.size();
      for (int i : splittable) {
        if (count >= static_cast<size_t>(quota)) break;
        const size_t before = next.size();
        SplitNode(nodes[i], corners, index, &next);
        was_split[i] = 1;
        count += next.size() - before - 1;
      }
      for (size_t i = 0; i < nodes.size(); ++i) {
        if (!was_split[i]) next.push_back(nodes[i]);
      }
    }
    nodes.swap(next);
  }

  kept.reserve(nodes.size());
  for (const QuadNode& n : nodes) {
    int best = index[n.begin];
    for (int k = n.begin + 1; k < n.end; ++k) {
      if (corners[index[k]].response > corners[best].response) best = index[k];
    }
    kept.push_back(best);
  }
  if (static_cast<int>(kept.size()) > quota) {
    std::nth_element(kept.begin(), kept.begin() + quota, kept.end(),
                     [&](int a, int b) { return corners[a].response > corners[b].response; });
    kept.resize(quota);
  }
  std::sort(kept.begin(), kept.end());
  return kept;
}

OrbExtractor::OrbExtractor(const OrbOptions& options) : options_(options) {
  if (options.num_features <= 0) throw ConfigError("ORBextractor.nFeatures must be positive");
  if (options.num_levels < 1 || options.num_levels > 32) throw ConfigError("ORBextractor.nLevels must be in 1..32");
  if (!(options.scale_factor > 1.0) || !std::isfinite(options.scale_factor)) {
    throw ConfigError("ORBextractor.scaleFactor must be > 1");
  }
  if (options.initial_fast_threshold < 1 || options.initial_fast_threshold > 254 ||
      options.min_fast_threshold < 1 || options.min_fast_threshold > 254) {
    throw ConfigError("ORBextractor.iniThFAST / minThFAST must be in 1..254");
  }
  scales_ = ScalePyramid::Make(options.num_levels, options.scale_factor);
  features_per_level_ = FeaturesPerLevel(options.num_features, options.num_levels, options.scale_factor);
  pyramid_.resize(options.num_levels);
  blurred_.resize(options.num_levels);
}

void OrbExtractor::BuildPyramid(const cv::Mat& gray) {
  pyramid_[0] = gray;
  for (int l = 1; l < options_.num_levels; ++l) {
    const cv::Size size(cvRound(gray.cols * scales_.inv_scale_factors[l]),
                        cvRound(gray.rows * scales_.inv_scale_factors[l]));
    // From the previous level, as ORB-SLAM2: each step is a mild 1/1.2 shrink.
    cv::resize(pyramid_[l - 1], pyramid_[l], size, 0, 0, cv::INTER_LINEAR);
  }
}

void DetectCellCorners(const cv::Mat& view, int strict, int lenient, std::vector<cv::KeyPoint>* corners) {
  corners->clear();
  const int width = view.cols, height = view.rows;
  if (width < 7 || height < 7) return;
  lenient = std::min(lenient, strict);
  // Cells of ~30 px over the detection area: a cell keeps its strict corners, or all its
  // lenient ones when it has no strict corner (textureless regions still get features).
  const int num_cols = std::max(1, width / kOrbCellSize), num_rows = std::max(1, height / kOrbCellSize);
  const int cell_w = (width + num_cols - 1) / num_cols, cell_h = (height + num_rows - 1) / num_rows;
  auto cell_of = [&](const cv::KeyPoint& c) {
    // Corner coordinates are relative to the view, detection starts at 3.
    const int cx = std::min(std::max(static_cast<int>(c.pt.x) - 3, 0) / cell_w, num_cols - 1);
    const int cy = std::min(std::max(static_cast<int>(c.pt.y) - 3, 0) / cell_h, num_rows - 1);
    return cy * num_cols + cx;
  };
  // OpenCV's FAST score does not depend on the threshold (a pixel is a corner at t iff
  // score >= t), and a corner with score >= t is a local maximum among the corners at t iff it
  // is one among the corners at a lower threshold (weaker neighbours never suppress it). So the
  // strict pass over the whole view gives exactly the strict corners a lenient pass would keep,
  // at 0.9 instead of 2.4 ms per frame (its quick test rejects more pixels), and the lenient
  // pass runs only where a cell has no strict corner: on each row's runs of such cells plus the
  // one-pixel ring whose scores its non-maximum suppression reads, clipped to the view's
  // detection area (outside which a whole-view pass scores nothing either). 1.95 instead of
  // 2.4 ms per frame in all; the same corners (tests/features, CellCornersEqualOneLenientPass).
  cv::FAST(view, *corners, strict, true);
  std::vector<char> has_strict(num_cols * num_rows, 0);
  for (const cv::KeyPoint& c : *corners) has_strict[cell_of(c)] = 1;
  if (lenient == strict) return;
  std::vector<cv::KeyPoint> cell_corners;
  bool added = false;
  for (int cy = 0; cy < num_rows; ++cy) {
    // Each run of neighbouring cells without a strict corner in one pass (fewer ring pixels
    // scored twice).
    for (int run_begin = 0; run_begin < num_cols;) {
      if (has_strict[cy * num_cols + run_begin]) {
        ++run_begin;
        continue;
      }
      int run_end = run_begin + 1;
      while (run_end < num_cols && !has_strict[cy * num_cols + run_end]) ++run_end;
      // The run's detection pixels (cell_of's inverse, the last row and column to the end).
      const int x0 = 3 + run_begin * cell_w;
      const int x1 = run_end == num_cols ? width - 3 : std::min(width - 3, 3 + run_end * cell_w);
      const int y0 = 3 + cy * cell_h, y1 = cy == num_rows - 1 ? height - 3 : std::min(height - 3, y0 + cell_h);
      if (x0 < x1 && y0 < y1) {
        const int dx0 = std::max(3, x0 - 1), dx1 = std::min(width - 3, x1 + 1);
        const int dy0 = std::max(3, y0 - 1), dy1 = std::min(height - 3, y1 + 1);
        const cv::Rect sub(dx0 - 3, dy0 - 3, dx1 - dx0 + 6, dy1 - dy0 + 6);
        cv::FAST(view(sub), cell_corners, lenient, true);
        for (cv::KeyPoint c : cell_corners) {
          c.pt.x += static_cast<float>(sub.x);
          c.pt.y += static_cast<float>(sub.y);
          const int cell = cell_of(c);
          if (cell / num_cols == cy && !has_strict[cell] && cell % num_cols >= run_begin && cell % num_cols < run_end) {
            corners->push_back(c);
            added = true;
          }
        }
      }
      run_begin = run_end;
    }
  }
  // FAST's own order (rows, then columns), as one whole-view pass would list them.
  if (added) {
    std::sort(corners->begin(), corners->end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
      return a.pt.y < b.pt.y || (a.pt.y == b.pt.y && a.pt.x < b.pt.x);
    });
  }
}

void OrbExtractor::DetectLevel(int level, std::vector<cv::KeyPoint>* corners) {
  corners->clear();
  const cv::Mat& image = pyramid_[level];
  // FAST needs 3 px around a corner, so it runs on the image less (edge - 3) per side and
  // its corners land exactly kOrbEdgeThreshold inside the level.
  constexpr int kBorder = kOrbEdgeThreshold - 3;
  const int width = image.cols - 2 * kBorder, height = image.rows - 2 * kBorder;
  if (width < 7 || height < 7) return;
  DetectCellCorners(image(cv::Rect(kBorder, kBorder, width, height)), options_.initial_fast_threshold,
                    options_.min_fast_threshold, &cell_corners_);
  corners->reserve(cell_corners_.size());
  for (cv::KeyPoint c : cell_corners_) {
    c.pt.x += kBorder;
    c.pt.y += kBorder;
    corners->push_back(c);
  }
}

void OrbExtractor::Extract(const cv::Mat& gray, std::vector<cv::KeyPoint>* keypoints,
                           std::vector<Descriptor>* descriptors) {
  if (gray.empty() || gray.type() != CV_8UC1) {
    throw InputError("ORB extractor: expected a non-empty 8-bit single-channel image, got type " +
                     std::to_string(gray.type()) + " size " + std::to_string(gray.cols) + "x" +
                     std::to_string(gray.rows));
  }
  using Clock = std::chrono::steady_clock;
  timing_ = Timing();
  const auto start = Clock::now();
  const double cpu_start = ProcessCpuMilliseconds();
  BuildPyramid(gray);
  timing_.pyramid_ms = MillisecondsSince(start);

  keypoints->clear();
  descriptors->clear();
  keypoints->reserve(options_.num_features);
  descriptors->reserve(options_.num_features);
  for (int level = 0; level < options_.num_levels; ++level) {
    const cv::Mat& image = pyramid_[level];
    auto t = Clock::now();
    DetectLevel(level, &corners_);
    timing_.fast_ms += MillisecondsSince(t);
    if (corners_.empty()) continue;

    t = Clock::now();
    const cv::Rect2f region(kOrbEdgeThreshold, kOrbEdgeThreshold, image.cols - 2.0f * kOrbEdgeThreshold,
                            image.rows - 2.0f * kOrbEdgeThreshold);
    order_ = DistributeQuadtree(corners_, region, features_per_level_[level]);
    timing_.distribute_ms += MillisecondsSince(t);

    t = Clock::now();
    const size_t first = keypoints->size();
    // Level pixel centres map to level 0 through the actual size ratio of the two images
    // (x0 = (x + 0.5) * s - 0.5), not the nominal scale, so coarse levels are unbiased.
    const float sx = static_cast<float>(gray.cols) / image.cols;
    const float sy = static_cast<float>(gray.rows) / image.rows;
    for (int i : order_) {
      cv::KeyPoint kp = corners_[i];
      kp.angle = OrbOrientation(image, cv::Point(cvRound(kp.pt.x), cvRound(kp.pt.y)));
      kp.octave = level;
      kp.size = kOrbPatchSize * scales_.scale_factors[level];
      keypoints->push_back(kp);
    }
    timing_.orientation_ms += MillisecondsSince(t);

    t = Clock::now();
    cv::Mat& blurred = blurred_[level];  // one buffer per level: no reallocation per frame
    cv::GaussianBlur(image, blurred, cv::Size(7, 7), 2, 2, cv::BORDER_REFLECT_101);
    timing_.blur_ms += MillisecondsSince(t);

    t = Clock::now();
    for (size_t k = first; k < keypoints->size(); ++k) {
      cv::KeyPoint& kp = (*keypoints)[k];
      descriptors->push_back(OrbDescriptor(blurred, cv::Point(cvRound(kp.pt.x), cvRound(kp.pt.y)), kp.angle));
      if (level > 0) {
        kp.pt.x = (kp.pt.x + 0.5f) * sx - 0.5f;
        kp.pt.y = (kp.pt.y + 0.5f) * sy - 0.5f;
      }
    }
    timing_.descriptor_ms += MillisecondsSince(t);
  }
  timing_.total_ms = MillisecondsSince(start);
  timing_.cpu_ms = ProcessCpuMilliseconds() - cpu_start;
}

}  // namespace voom
