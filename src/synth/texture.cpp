#include "texture.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace voom::synth {

namespace {

inline uint32_t Avalanche(uint32_t h) {
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}

// Odd multipliers spread x and y over all bits before one avalanche; the seed is
// pre-mixed by the caller's choice of seeds (themselves hashes).
inline uint32_t Hash2(int32_t x, int32_t y, uint32_t seed) {
  return Avalanche(seed ^ (uint32_t(x) * 0x9e3779b1u) ^ (uint32_t(y) * 0x85ebca77u + 0x27d4eb2fu));
}

inline float Unit(uint32_t h) { return float(h >> 8) * (1.0f / 16777216.0f); }

inline float Clamp01(float x) { return x < 0 ? 0 : (x > 1 ? 1 : x); }

// Coverage of a feature whose signed distance (metres, negative inside) is `dist`,
// for a pixel of width `footprint`: a linear ramp one pixel wide.
inline float Cover(float dist, float footprint) { return Clamp01(0.5f - dist / footprint); }

// Contrast kept for a feature of size `size` seen with pixel footprint `footprint`:
// 0 below one pixel, full from three pixels.
inline float Lod(float size, float footprint) { return Clamp01((size / footprint - 1.0f) * 0.5f); }

// Value noise: hashed lattice values, bicubic-smoothstep interpolation; range [0, 1].
float ValueNoise(float s, float t, uint32_t seed) {
  const float fs = std::floor(s), ft = std::floor(t);
  const int32_t i = int32_t(fs), j = int32_t(ft);
  float x = s - fs, y = t - ft;
  x = x * x * (3 - 2 * x);
  y = y * y * (3 - 2 * y);
  const float v00 = Unit(Hash2(i, j, seed)), v10 = Unit(Hash2(i + 1, j, seed));
  const float v01 = Unit(Hash2(i, j + 1, seed)), v11 = Unit(Hash2(i + 1, j + 1, seed));
  const float a = v00 + (v10 - v00) * x;
  const float b = v01 + (v11 - v01) * x;
  return a + (b - a) * y;
}

// Multi-octave value noise with feature size `size` (metres) for the first octave;
// octaves finer than the pixel footprint are faded out. Range about [-0.5, 0.5].
float Fbm(float s, float t, float size, int octaves, float footprint, uint32_t seed) {
  float sum = 0, amplitude = 1, norm = 0;
  for (int k = 0; k < octaves; ++k) {
    const float lod = Lod(size, footprint);
    sum += amplitude * lod * (ValueNoise(s / size, t / size, seed + 1013u * k) - 0.5f);
    norm += amplitude;
    amplitude *= 0.55f;
    size *= 0.5f;
  }
  return sum / norm * 1.6f;
}

// Random discs on a grid of `cell` metres: in each cell with probability `density` a
// disc of radius 12-32% of the cell. Returns coverage in [0, 1].
float Spots(float s, float t, float cell, float density, float footprint, uint32_t seed) {
  const float cs = std::floor(s / cell), ct = std::floor(t / cell);
  const uint32_t h = Hash2(int32_t(cs), int32_t(ct), seed);
  if (Unit(h) >= density) return 0;
  const float radius = cell * (0.12f + 0.2f * Unit(Avalanche(h + 3)));
  const float lod = Lod(2 * radius, footprint);
  if (lod <= 0) return 0;
  const float cx = (cs + 0.3f + 0.4f * Unit(Avalanche(h + 1))) * cell;
  const float cy = (ct + 0.3f + 0.4f * Unit(Avalanche(h + 2))) * cell;
  const float dist = std::sqrt((s - cx) * (s - cx) + (t - cy) * (t - cy)) - radius;
  return lod * Cover(dist, footprint);
}

struct CellHit {
  int32_t i, j;
  float edge_dist;  // distance to the nearest cell edge, metres
};

// Running-bond cells (bricks, planks): rows of height `h`, cells of width `w`, every
// other row shifted by half a cell.
CellHit Bond(float s, float t, float w, float h) {
  const float row = std::floor(t / h);
  const float shift = (int32_t(row) & 1) ? 0.5f * w : 0.0f;
  const float col = std::floor((s + shift) / w);
  const float fx = s + shift - col * w, fy = t - row * h;
  const float edge = std::min(std::min(fx, w - fx), std::min(fy, h - fy));
  return {int32_t(col), int32_t(row), edge};
}

Eigen::Vector3f Palette(uint32_t seed, float lo, float hi) {
  return Eigen::Vector3f(lo + (hi - lo) * Unit(Avalanche(seed + 11)),
                         lo + (hi - lo) * Unit(Avalanche(seed + 12)),
                         lo + (hi - lo) * Unit(Avalanche(seed + 13)));
}

Eigen::Vector3f Mix(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float t) { return a + (b - a) * t; }

Eigen::Vector3f FloorTiles(float s, float t, float fp, uint32_t seed) {
  const float tile = 0.30f, grout = 0.006f;
  const CellHit cell = Bond(s, t, tile, tile);
  const float tone = 0.55f + 0.35f * (Unit(Hash2(cell.i, cell.j, seed)) - 0.5f) * 2.0f;
  float lum = tone * (1.0f + 0.45f * Fbm(s, t, 0.05f, 3, fp, seed + 7));
  lum *= 1.0f - 0.6f * Spots(s, t, 0.07f, 0.55f, fp, seed + 9);
  lum += 0.35f * Spots(s + 0.031f, t + 0.017f, 0.045f, 0.35f, fp, seed + 19);
  const Eigen::Vector3f base = Mix(Eigen::Vector3f(0.62f, 0.52f, 0.42f), Palette(seed, 0.3f, 0.8f), 0.3f);
  const float g = Lod(2 * grout, fp) * Cover(cell.edge_dist - grout, fp);
  return Mix(base * lum, Eigen::Vector3f(0.16f, 0.16f, 0.18f), g);
}

Eigen::Vector3f WallBricks(float s, float t, float fp, uint32_t seed) {
  const float mortar = 0.008f;
  const CellHit cell = Bond(s, t, 0.25f, 0.085f);
  const uint32_t h = Hash2(cell.i, cell.j, seed);
  const float tone = 0.45f + 0.4f * Unit(h);
  float lum = tone * (1.0f + 0.5f * Fbm(s, t, 0.04f, 3, fp, seed + 3));
  lum *= 1.0f - 0.5f * Spots(s, t, 0.06f, 0.4f, fp, seed + 5);
  const Eigen::Vector3f brick = Mix(Eigen::Vector3f(0.70f, 0.42f, 0.32f), Palette(h, 0.3f, 0.9f), 0.35f);
  const float m = Lod(2 * mortar, fp) * Cover(cell.edge_dist - mortar, fp);
  return Mix(brick * lum, Eigen::Vector3f(0.85f, 0.83f, 0.78f), m);
}

Eigen::Vector3f Ceiling(float s, float t, float fp, uint32_t seed) {
  const CellHit cell = Bond(s, t, 0.6f, 0.6f);
  const float lum = 0.8f + 0.1f * Unit(Hash2(cell.i, cell.j, seed)) + 0.15f * Fbm(s, t, 0.1f, 2, fp, seed);
  const float seam = Lod(0.01f, fp) * Cover(cell.edge_dist - 0.005f, fp);
  return Eigen::Vector3f(0.9f, 0.9f, 0.88f) * lum * (1.0f - 0.5f * seam);
}

Eigen::Vector3f Wood(float s, float t, float fp, uint32_t seed) {
  // Planks along s; grain lines are thresholded warped stripes (sharp, curved edges).
  const CellHit plank = Bond(s, t, 0.7f, 0.11f);
  const uint32_t h = Hash2(plank.i, plank.j, seed);
  const float tone = 0.55f + 0.3f * (Unit(h) - 0.5f) * 2.0f;
  const float warp = 3.0f * Fbm(s, t, 0.15f, 2, fp, seed + 1) + 0.8f * Unit(h);
  const float period = 0.018f;
  const float phase = t / period + warp;
  const float fr = phase - std::floor(phase);
  const float grain_dist = (std::abs(fr - 0.5f) - 0.3f) * period;  // dark band 40% of the period
  const float grain = Lod(0.4f * period, fp) * Cover(-grain_dist, fp);
  float lum = tone * (1.0f - 0.35f * grain) * (1.0f + 0.3f * Fbm(s, t, 0.03f, 2, fp, seed + 2));
  lum *= 1.0f - 0.55f * Spots(s, t, 0.09f, 0.45f, fp, seed + 4);
  lum += 0.3f * Spots(s + 0.02f, t + 0.05f, 0.05f, 0.3f, fp, seed + 6);
  const Eigen::Vector3f base = Mix(Eigen::Vector3f(0.68f, 0.48f, 0.30f), Palette(seed, 0.3f, 0.7f), 0.25f);
  const float gap = Lod(0.006f, fp) * Cover(plank.edge_dist - 0.003f, fp);
  return Mix(base * lum, Eigen::Vector3f(0.12f, 0.09f, 0.07f), gap);
}

Eigen::Vector3f ObjectTexture(float s, float t, float fp, uint32_t seed) {
  // Two colours of clearly different brightness, one of three patterns per surface.
  const Eigen::Vector3f light = Palette(seed, 0.55f, 0.95f);
  const Eigen::Vector3f dark = Palette(seed + 101, 0.05f, 0.4f);
  const uint32_t kind = Avalanche(seed) % 3;
  float pattern;
  if (kind == 0) {  // stripes, warped
    const float period = 0.02f + 0.02f * Unit(Avalanche(seed + 5));
    const float phase = (s + t * 0.4f) / period + 1.5f * Fbm(s, t, 0.06f, 2, fp, seed + 1);
    const float fr = phase - std::floor(phase);
    pattern = Lod(0.5f * period, fp) * Cover((std::abs(fr - 0.5f) - 0.25f) * period, fp);
    pattern = 0.5f + (pattern - 0.5f) * 1.0f;
  } else if (kind == 1) {  // checker
    const float cell = 0.018f + 0.015f * Unit(Avalanche(seed + 6));
    const float cs = s / cell, ct = t / cell;
    const float fs = cs - std::floor(cs), ft = ct - std::floor(ct);
    const bool odd = ((int32_t(std::floor(cs)) + int32_t(std::floor(ct))) & 1) != 0;
    const float edge = std::min(std::min(fs, 1 - fs), std::min(ft, 1 - ft)) * cell;
    const float inside = Cover(-edge, fp);  // 1 in the cell interior, ramps at edges
    const float value = odd ? 1.0f : 0.0f;
    const float lod = Lod(cell, fp);
    pattern = 0.5f + lod * ((0.5f + (value - 0.5f) * inside) - 0.5f);
  } else {  // blobs: thresholded noise
    const float size = 0.03f + 0.02f * Unit(Avalanche(seed + 7));
    const float n = ValueNoise(s / size, t / size, seed + 2) - 0.5f;
    // Noise changes by ~1 per `size`; use that as its gradient for the edge ramp.
    pattern = 0.5f + Lod(size, fp) * (Cover(-n * size * 0.7f, fp) - 0.5f);
  }
  pattern = Clamp01(pattern + 0.6f * Spots(s, t, 0.035f, 0.3f, fp, seed + 9) -
                    0.6f * Spots(s + 0.013f, t, 0.05f, 0.3f, fp, seed + 10));
  const float grain = 1.0f + 0.2f * Fbm(s, t, 0.015f, 2, fp, seed + 3);
  return Mix(dark, light, pattern) * grain;
}

}  // namespace

Eigen::Vector3f SurfaceAlbedo(const Primitive& primitive, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                              float footprint) {
  // Texture coordinates (s, t) in metres on the surface.
  float s = 0, t = 0;
  uint32_t seed = primitive.texture_seed;
  switch (primitive.shape) {
    case Shape::kPlane:
      s = float(p.x());
      t = float(p.y());
      break;
    case Shape::kBox: {
      const int face = FaceIndex(primitive, n);
      const int axis = face / 2;
      // Face coordinates: for the top and bottom faces (local z) run s along x, so table
      // planks follow the table's length.
      const int a = axis == 2 ? 0 : (axis == 0 ? 1 : 0);
      const int b = axis == 2 ? 1 : 2;
      s = float(p[a]);
      t = float(p[b]);
      seed += 0x68e31da4u * uint32_t(face + 1);
      break;
    }
    case Shape::kEllipsoid: {
      // Cylindrical mapping: arc length around the vertical axis, height along it.
      const double mean_radius = 0.5 * (primitive.half_size.x() + primitive.half_size.y());
      s = float(std::atan2(p.y(), p.x()) * mean_radius);
      t = float(p.z());
      break;
    }
  }
  // Shift so small negative coordinates do not all fall in one lattice row of the hash.
  s += 37.0f;
  t += 53.0f;
  switch (primitive.texture) {
    case TextureStyle::kFloorTiles:
      return FloorTiles(s, t, footprint, seed);
    case TextureStyle::kWallBricks:
      return WallBricks(s, t, footprint, seed);
    case TextureStyle::kCeiling:
      return Ceiling(s, t, footprint, seed);
    case TextureStyle::kWood:
      return Wood(s, t, footprint, seed);
    case TextureStyle::kObject:
      return ObjectTexture(s, t, footprint, seed);
  }
  return Eigen::Vector3f(0.5f, 0.5f, 0.5f);
}

int FaceIndex(const Primitive& primitive, const Eigen::Vector3d& n) {
  if (primitive.shape != Shape::kBox) return 0;
  int axis = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(n[i]) > std::abs(n[axis])) axis = i;
  return 2 * axis + (n[axis] > 0 ? 1 : 0);
}

Eigen::Vector3f MeanAlbedo(const Primitive& primitive, int face, float footprint) {
  // Sample spacing incommensurate with the brick, tile and plank sizes, so the grid does
  // not alias with their patterns.
  const bool plane = primitive.shape == Shape::kPlane;
  const int axis = plane ? 2 : face / 2;
  const double sign = plane || (face & 1) ? 1.0 : -1.0;
  const Eigen::Vector3d half = plane ? Eigen::Vector3d(3.0, 3.0, 0.0) : primitive.half_size;
  const int samples = plane ? 48 : 16;
  const int a = (axis + 1) % 3, b = (axis + 2) % 3;
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  n[axis] = sign;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = 0; i < samples; ++i) {
    for (int j = 0; j < samples; ++j) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      p[axis] = sign * half[axis];
      p[a] = half[a] * (2 * (i + 0.5 + 0.1234 * std::sin(7.1 * j)) / samples - 1);
      p[b] = half[b] * (2 * (j + 0.5 + 0.1234 * std::sin(5.3 * i)) / samples - 1);
      sum += SurfaceAlbedo(primitive, p, n, footprint).cast<double>();
    }
  }
  return Eigen::Vector3f((sum / double(samples * samples)).cast<float>());
}

}  // namespace voom::synth
