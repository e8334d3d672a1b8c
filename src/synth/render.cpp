#include "voom/synth/render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "random.h"
#include "texture.h"
#include "voom/core/error.h"

namespace voom::synth {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kRowBlock = 8;  // rows per work unit; blocks are dealt round-robin to threads
// Texture loss: mean albedos at footprints 2 mm .. 64 mm (beyond, the textures are flat).
constexpr int kFadeLevels = 6;
constexpr float kFadeFootprint0 = 0.002f;

// Per-view copy of a primitive with its ray origin already in the local frame.
struct PreparedPrimitive {
  const Primitive* primitive;
  Eigen::Matrix3d local_from_world;
  Eigen::Vector3d origin_local = Eigen::Vector3d::Zero();  // set by PlaceOrigin
  // Bounding sphere (world centre minus ray origin, squared radius); planes have none.
  bool has_sphere = false;
  Eigen::Vector3d center_from_origin = Eigen::Vector3d::Zero();
  double center_distance2 = 0;  // |centre - origin|^2
  double radius2 = 0;
  // Planes: world normal and signed height of the origin above the plane, so the hit is
  // s = -height / (normal . d) without a change of frame.
  Eigen::Vector3d plane_normal_world = Eigen::Vector3d::Zero();
  double origin_height = 0;
  // Texture loss (RenderOptions::surface_texture < 1, non-object primitives only).
  bool faded = false;
  // Mean albedo per box face (FaceIndex; planes use face 0) and footprint level
  // k = kFadeFootprint0 * 2^k, interpolated in log footprint.
  Eigen::Vector3f mean_albedo[6][kFadeLevels];
};

// All primitives of one view, with one bounding sphere around the non-planar ones (the
// furniture and objects gather around the table), so rays towards walls and floor skip
// them with a single test.
struct PreparedScene {
  std::vector<PreparedPrimitive> planes;
  std::vector<PreparedPrimitive> solids;
  bool has_group_sphere = false;
  Eigen::Vector3d group_center_from_origin;
  double group_center_distance2 = 0;
  double group_radius2 = 0;
};

// The pose-independent part of a view: primitive frames, plane normals, radii and the
// faded surfaces' mean albedos. PlaceOrigin completes it for one ray origin.
PreparedScene PrepareScene(const SynthScene& scene, double surface_texture) {
  PreparedScene prepared;
  for (const Primitive& prim : scene.primitives()) {
    PreparedPrimitive p;
    p.primitive = &prim;
    if (surface_texture < 1.0 && prim.object_id == 0) {
      p.faded = true;
      for (int face = 0; face < (prim.shape == Shape::kBox ? 6 : 1); ++face)
        for (int k = 0; k < kFadeLevels; ++k)
          p.mean_albedo[face][k] = MeanAlbedo(prim, face, kFadeFootprint0 * float(1 << k));
    }
    p.local_from_world = prim.world_from_local.RotationMatrix().transpose();
    if (prim.shape == Shape::kPlane) {
      p.plane_normal_world = prim.world_from_local.RotationMatrix().col(2);
      prepared.planes.push_back(p);
      continue;
    }
    const double radius = prim.shape == Shape::kBox ? prim.half_size.norm() : prim.half_size.maxCoeff();
    p.radius2 = radius * radius;
    prepared.solids.push_back(p);
  }
  return prepared;
}

// Sets every origin-dependent field of `prepared` for rays from `origin_world`.
void PlaceOrigin(const Eigen::Vector3d& origin_world, PreparedScene* prepared) {
  for (PreparedPrimitive& p : prepared->planes) {
    p.origin_local = p.local_from_world * (origin_world - p.primitive->world_from_local.translation());
    p.origin_height = p.origin_local.z();
  }
  for (PreparedPrimitive& p : prepared->solids) {
    const Eigen::Vector3d& center = p.primitive->world_from_local.translation();
    p.origin_local = p.local_from_world * (origin_world - center);
    p.center_from_origin = center - origin_world;
    p.center_distance2 = p.center_from_origin.squaredNorm();
    // No culling when the camera is inside the sphere (cannot happen on the default
    // paths, but keeps the renderer correct for any pose).
    p.has_sphere = p.center_distance2 > p.radius2;
  }
  prepared->has_group_sphere = false;
  if (prepared->solids.empty()) return;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : prepared->solids) centroid += p.center_from_origin;
  centroid /= double(prepared->solids.size());
  double radius = 0;
  bool all = true;
  for (const auto& p : prepared->solids) {
    radius = std::max(radius, (p.center_from_origin - centroid).norm() + std::sqrt(p.radius2));
    all = all && p.has_sphere;
  }
  prepared->group_center_from_origin = centroid;
  prepared->group_center_distance2 = centroid.squaredNorm();
  prepared->group_radius2 = radius * radius;
  prepared->has_group_sphere = all && prepared->group_center_distance2 > prepared->group_radius2;
}

// Ray-sphere rejection for the ray s d (s > 0) and a sphere at c (origin outside):
// the closest approach is at s* = (d.c) / (d.d) with squared distance |c|^2 - (d.c)^2/(d.d);
// the ray misses when that exceeds r^2, or when the sphere is entered beyond `best_s`.
inline bool SphereMissed(const Eigen::Vector3d& d, double dd, const Eigen::Vector3d& c, double c2, double r2,
                         double best_s) {
  const double b = d.dot(c);
  if (b <= 0) return true;
  const double slack = r2 * dd - (c2 * dd - b * b);  // (r^2 - h^2) dd
  if (slack < 0) return true;
  if (best_s < kInf && (b - std::sqrt(slack)) > best_s * dd) return true;
  return false;
}

struct PixelHit {
  double s = kInf;  // ray parameter; the camera ray has d_cam.z = 1, so s is the depth z
  const PreparedPrimitive* prim = nullptr;
  Eigen::Vector3d normal_local;
};

inline PixelHit Trace(const PreparedScene& prepared, const Eigen::Vector3d& d) {
  PixelHit best;
  for (const PreparedPrimitive& p : prepared.planes) {
    const double dn = p.plane_normal_world.dot(d);
    if (std::abs(dn) < 1e-300) continue;
    const double s = -p.origin_height / dn;
    if (s > 1e-9 && s < best.s) {
      best.s = s;
      best.prim = &p;
      best.normal_local = Eigen::Vector3d::UnitZ();
    }
  }
  const double dd = d.squaredNorm();
  if (prepared.has_group_sphere &&
      SphereMissed(d, dd, prepared.group_center_from_origin, prepared.group_center_distance2,
                   prepared.group_radius2, best.s))
    return best;
  for (const PreparedPrimitive& p : prepared.solids) {
    if (p.has_sphere && SphereMissed(d, dd, p.center_from_origin, p.center_distance2, p.radius2, best.s))
      continue;
    const Eigen::Vector3d dl = p.local_from_world * d;
    Eigen::Vector3d normal;
    double s = -1;
    if (p.primitive->shape == Shape::kBox) {
      s = IntersectBoxLocal(p.origin_local, dl, p.primitive->half_size, 1e-9, &normal);
    } else {
      s = IntersectEllipsoidLocal(p.origin_local, dl, p.primitive->half_size, 1e-9, &normal);
    }
    if (s > 0 && s < best.s) {
      best.s = s;
      best.prim = &p;
      best.normal_local = normal;
    }
  }
  return best;
}

// Fixed light: directional key light plus a sky term, so appearance depends only on the
// surface orientation, never on the viewpoint.
inline float Shade(const Eigen::Vector3d& normal_world) {
  static const Eigen::Vector3d light = Eigen::Vector3d(0.3, -0.5, 1.0).normalized();
  const double key = std::max(0.0, normal_world.dot(light));
  const double sky = 0.5 + 0.5 * normal_world.z();
  return float(0.38 + 0.42 * key + 0.2 * sky);
}

inline uint8_t ToByte(float v) {
  const float x = v * 255.0f + 0.5f;
  return uint8_t(x < 0 ? 0 : (x > 255 ? 255 : x));
}

template <class Fn>
void ParallelRows(int rows, int threads, Fn&& fn) {
  const int blocks = (rows + kRowBlock - 1) / kRowBlock;
  threads = std::max(1, std::min(threads, blocks));
  auto work = [&](int k) {
    for (int block = k; block < blocks; block += threads) {
      const int v1 = std::min(rows, (block + 1) * kRowBlock);
      for (int v = block * kRowBlock; v < v1; ++v) fn(v);
    }
  };
  if (threads == 1) {
    work(0);
    return;
  }
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(work, k);
  work(0);
  for (auto& t : pool) t.join();
}

// Kinect-like depth: readings lost outside the range, at grazing incidence, at depth
// edges and at random; the rest perturbed in disparity d = fb / z by Gaussian noise and
// quantised to the sensor's disparity step, z' = fb / q(d + n). This makes
// sigma_z = sigma_d z^2 / fb, growing with z^2 as the Kinect's.
void CorruptDepth(const cv::Mat& clean, const cv::Mat& incidence_cos, const DepthNoiseOptions& noise,
                  uint64_t seed, int threads, cv::Mat* out) {
  const int w = clean.cols, h = clean.rows;
  *out = cv::Mat::zeros(h, w, CV_32F);
  ParallelRows(h, threads, [&](int v) {
    const float* row = clean.ptr<float>(v);
    const float* cosr = incidence_cos.ptr<float>(v);
    float* dst = out->ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const double z = row[u];
      if (!(z >= noise.min_depth && z <= noise.max_depth)) continue;
      if (cosr[u] < noise.grazing_cos) continue;
      Rng rng(HashCombine(seed, uint64_t(v) * uint64_t(w) + uint64_t(u)));
      if (rng.Bernoulli(noise.random_dropout)) continue;
      double jump = 0;
      if (u > 0) jump = std::max(jump, std::abs(row[u - 1] - z));
      if (u + 1 < w) jump = std::max(jump, std::abs(row[u + 1] - z));
      if (v > 0) jump = std::max(jump, std::abs(clean.ptr<float>(v - 1)[u] - z));
      if (v + 1 < h) jump = std::max(jump, std::abs(clean.ptr<float>(v + 1)[u] - z));
      const double edge_draw = rng.Uniform();
      if (jump > noise.edge_jump * z && edge_draw < noise.edge_dropout) continue;
      const double disparity = noise.baseline_fx / z + noise.disparity_sigma * rng.Normal();
      const double quantised = std::round(disparity / noise.disparity_step) * noise.disparity_step;
      if (quantised <= 0) continue;
      dst[u] = float(noise.baseline_fx / quantised);
    }
  });
}

// Shading of one image row: the image-wide constants and the outputs.
struct RowRenderer {
  const PinholeCamera& camera;
  double inv_fx, inv_fy;
  float mean_focal;
  float contrast;  // RenderOptions::surface_texture
  RenderedFrame* frame;
  cv::Mat* incidence_cos;

  void Render(const PreparedScene& prepared, const Eigen::Matrix3d& world_from_cam_rotation, int v) const;
};

void RowRenderer::Render(const PreparedScene& prepared, const Eigen::Matrix3d& world_from_cam_rotation,
                         int v) const {
  uint8_t* color = frame->color.ptr<uint8_t>(v);
  float* depth = frame->depth.ptr<float>(v);
  uint8_t* ids = frame->instances.ptr<uint8_t>(v);
  float* cosr = incidence_cos->ptr<float>(v);
  const double y = (v - camera.cy) * inv_fy;
  for (int u = 0; u < camera.width; ++u) {
    const Eigen::Vector3d dir_cam((u - camera.cx) * inv_fx, y, 1.0);
    const Eigen::Vector3d dir = world_from_cam_rotation * dir_cam;
    const PixelHit hit = Trace(prepared, dir);
    if (!hit.prim) {
      color[3 * u] = color[3 * u + 1] = color[3 * u + 2] = 0;
      depth[u] = 0;
      ids[u] = 0;
      cosr[u] = 0;
      continue;
    }
    const Primitive& prim = *hit.prim->primitive;
    Eigen::Vector3d normal = (prim.world_from_local.rotation() * hit.normal_local).normalized();
    const double dir_norm = dir.norm();
    double cos_in = normal.dot(dir) / dir_norm;
    if (cos_in > 0) normal = -normal;
    cos_in = std::abs(cos_in);
    const Eigen::Vector3d point_local = hit.prim->origin_local + hit.s * (hit.prim->local_from_world * dir);
    // Metres per pixel on the surface, stretched by the incidence (clamped at ~80 deg).
    const float footprint = float(hit.s * dir_norm / mean_focal / std::max(cos_in, 0.17));
    Eigen::Vector3f albedo = SurfaceAlbedo(prim, point_local, hit.normal_local, footprint);
    if (hit.prim->faded) {
      const Eigen::Vector3f* means = hit.prim->mean_albedo[FaceIndex(prim, hit.normal_local)];
      const float level = std::min(std::max(std::log2(footprint / kFadeFootprint0), 0.0f), kFadeLevels - 1.0f);
      const int k = std::min(int(level), kFadeLevels - 2);
      const Eigen::Vector3f mean = means[k] + (level - k) * (means[k + 1] - means[k]);
      albedo = mean + contrast * (albedo - mean);
    }
    const float light = Shade(normal);
    color[3 * u + 0] = ToByte(albedo.z() * light);  // BGR
    color[3 * u + 1] = ToByte(albedo.y() * light);
    color[3 * u + 2] = ToByte(albedo.x() * light);
    depth[u] = float(hit.s);
    ids[u] = uint8_t(prim.object_id);
    cosr[u] = float(cos_in);
  }
}

// Renders with one pose for every row (poses.size() == 1) or one pose per row
// (poses.size() == camera.height).
RenderedFrame RenderWithPoses(const SynthScene& scene, const PinholeCamera& camera,
                              const std::vector<Rigid3>& world_from_cam, const RenderOptions& options) {
  if (camera.width <= 0 || camera.height <= 0 || !(camera.fx > 0) || !(camera.fy > 0))
    throw ConfigError("synth: camera needs a positive size and focal length");
  if (scene.primitives().empty()) throw ConfigError("synth: empty scene");
  for (const auto& object : scene.objects())
    if (object.id > 255) throw ConfigError("synth: at most 255 objects fit the 8-bit instance mask");
  if (!(options.surface_texture >= 0.0 && options.surface_texture <= 1.0))
    throw ConfigError("synth: surface texture contrast must be in [0, 1]");

  const int w = camera.width, h = camera.height;
  RenderedFrame frame;
  frame.color.create(h, w, CV_8UC3);
  frame.depth.create(h, w, CV_32F);
  frame.instances.create(h, w, CV_8U);
  cv::Mat incidence_cos(h, w, CV_32F);

  PreparedScene prepared = PrepareScene(scene, options.surface_texture);
  const RowRenderer renderer{camera,
                             1.0 / camera.fx,
                             1.0 / camera.fy,
                             float(0.5 * (camera.fx + camera.fy)),
                             float(options.surface_texture),
                             &frame,
                             &incidence_cos};
  if (world_from_cam.size() == 1) {
    // Global shutter: the scene is placed once for the whole image.
    PlaceOrigin(world_from_cam[0].translation(), &prepared);
    const Eigen::Matrix3d rotation = world_from_cam[0].RotationMatrix();
    ParallelRows(h, options.threads, [&](int v) { renderer.Render(prepared, rotation, v); });
  } else {
    ParallelRows(h, options.threads, [&](int v) {
      PreparedScene row = prepared;
      PlaceOrigin(world_from_cam[size_t(v)].translation(), &row);
      renderer.Render(row, world_from_cam[size_t(v)].RotationMatrix(), v);
    });
  }

  frame.true_depth = frame.depth;
  if (options.depth_noise.enabled) {
    cv::Mat noisy;
    CorruptDepth(frame.depth, incidence_cos, options.depth_noise, options.noise_seed, options.threads,
                 &noisy);
    frame.depth = noisy;
  }
  return frame;
}

}  // namespace

RenderedFrame RenderFrame(const SynthScene& scene, const PinholeCamera& camera, const Rigid3& world_from_cam,
                          const RenderOptions& options) {
  return RenderWithPoses(scene, camera, {world_from_cam}, options);
}

RenderedFrame RenderFrameRowPoses(const SynthScene& scene, const PinholeCamera& camera,
                                  const std::vector<Rigid3>& world_from_cam_per_row, const RenderOptions& options) {
  if (camera.height <= 0 || world_from_cam_per_row.size() != size_t(camera.height))
    throw ConfigError("synth: a rolling-shutter rendering needs one pose per image row (" +
                      std::to_string(camera.height) + "), got " + std::to_string(world_from_cam_per_row.size()));
  return RenderWithPoses(scene, camera, world_from_cam_per_row, options);
}

cv::Mat DepthToU16(const cv::Mat& depth_m, double factor) {
  cv::Mat out(depth_m.rows, depth_m.cols, CV_16U);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* src = depth_m.ptr<float>(v);
    uint16_t* dst = out.ptr<uint16_t>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const double value = std::round(double(src[u]) * factor);
      dst[u] = src[u] > 0 ? uint16_t(std::min(65535.0, std::max(0.0, value))) : 0;
    }
  }
  return out;
}

}  // namespace voom::synth
