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

// Texture loss. A box has one texture per face (its own seed): FaceIndex (0..5, from the
// local normal, as SurfaceAlbedo picks the face; 0 for planes and ellipsoids) names it.
// MeanAlbedo is that face's mean albedo seen with pixel footprint `footprint` (features
// below a pixel already fade, not always to their mean: far bricks lose their light
// mortar), the colour a texture-less version of it has at that distance: the average of
// SurfaceAlbedo over a fine grid on the face, or on a 6 m x 6 m patch of a plane around its
// origin. Not meant for ellipsoids (objects keep their texture).
int FaceIndex(const Primitive& primitive, const Eigen::Vector3d& normal_local);
Eigen::Vector3f MeanAlbedo(const Primitive& primitive, int face, float footprint);

}  // namespace voom::synth
