#pragma once
// CPU ray caster for SynthScene: colour, depth and instance-id images of one view.
// Every pixel is a pure function of (scene, camera, its row's pose, options, pixel), so the result
// is identical for any thread count.
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/synth/scene.h"

namespace voom::synth {

// Kinect-like depth corruption (hard preset).
struct DepthNoiseOptions {
  bool enabled = false;
  double baseline_fx = 40.0;                // fx * baseline (m px) of the disparity model
  double disparity_sigma = 0.06;            // px; gives sigma_z = sigma_d z^2 / (fx b) ~ 1.5 mm z^2
  double disparity_step = 0.125;            // px; Kinect disparities come in 1/8 px steps
  double min_depth = 0.5, max_depth = 4.5;  // m; outside: no reading
  double grazing_cos = 0.2;                 // |cos(incidence)| below this: no reading
  double edge_jump = 0.04;                  // relative depth jump to a 4-neighbour marking an edge
  double edge_dropout = 0.6;                // probability of losing an edge pixel
  double random_dropout = 0.005;            // probability of losing any pixel
};

struct RenderOptions {
  int threads = 1;  // row bands are split over this many std::threads
  DepthNoiseOptions depth_noise;
  uint64_t noise_seed = 0;  // seed of the depth noise; combine the frame index into it
  // Contrast kept by the texture of the non-object surfaces (room and table): the albedo
  // is mean + surface_texture * (textured - mean), mean = the surface's mean albedo. 1 =
  // full texture (the default; images are then exactly as without this option), 0 = flat.
  // Objects always keep their texture. The revisit preset's texture loss sets it per frame.
  double surface_texture = 1.0;
};

struct RenderedFrame {
  cv::Mat color;      // CV_8UC3, BGR (cv::imwrite order)
  cv::Mat depth;      // CV_32F, metres along the optical axis (z); 0 = no reading
  cv::Mat instances;  // CV_8U, object id per pixel, 0 = no object
  cv::Mat true_depth;  // CV_32F, the ray-cast depth before any noise (shares `depth` when noise is off)
};

// Renders the view of a camera without distortion (distortion coefficients are ignored).
// Pixel (u, v) looks along K^-1 (u, v, 1) with the origin at the top-left pixel centre.
RenderedFrame RenderFrame(const SynthScene& scene, const PinholeCamera& camera, const Rigid3& world_from_cam,
                          const RenderOptions& options);

// Rolling shutter: image row v is rendered from world_from_cam_per_row[v] (colour, depth as
// z in that row's camera, instances, true_depth); the depth noise is applied to the whole
// image as in RenderFrame. With every pose equal the result is RenderFrame's. Throws
// ConfigError unless there is exactly one pose per row (camera.height).
RenderedFrame RenderFrameRowPoses(const SynthScene& scene, const PinholeCamera& camera,
                                  const std::vector<Rigid3>& world_from_cam_per_row, const RenderOptions& options);

// Depth in metres -> 16-bit PNG values round(z * factor), 0 stays 0, clamped to 65535.
cv::Mat DepthToU16(const cv::Mat& depth_m, double factor);

}  // namespace voom::synth
