#pragma once
// Procedural, view-independent surface textures. Everything is a hash of integer lattice
// coordinates and the surface's seed (no RNG state), so any pixel can be shaded in any
// order on any thread. Features smaller than a pixel fade to their mean (a cheap
// stand-in for mip-mapping) and feature edges get a one-pixel linear ramp, which keeps
// far and grazing surfaces from sparkling and ORB corners stable across views.
#include <Eigen/Core>

#include "voom/synth/scene.h"

namespace voom::synth {

// Albedo (linear RGB in [0, 1]) at a surface point given in the primitive's local frame,
// with its local normal (not necessarily unit) and the pixel footprint in metres.
Eigen::Vector3f SurfaceAlbedo(const Primitive& primitive, const Eigen::Vector3d& point_local,
                              const Eigen::Vector3d& normal_local, float footprint);

}  // namespace voom::synth
