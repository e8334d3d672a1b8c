#pragma once
// `voom export`: open formats from a saved map.
//
//   sparse      map points, coloured              sparse.pcd (binary) + sparse.ply
//   dense       keyframe depth fused in a voxel   dense.pcd (binary) + dense.ply
//               grid, coloured from the keyframes
//   octomap     occupancy from keyframe depth     octomap.bt (OcTree) + octomap_color.ot (ColorOcTree)
//   ellipsoids  one closed mesh per object        ellipsoids.ply + ellipsoids.obj + ellipsoids.mtl
//   tsdf        Open3D scalable TSDF mesh         tsdf_mesh.ply
//
// Every file is written to a temporary name and renamed, so an interrupted export leaves
// no broken file; `voom export` writes them into an OutputSet, so they also replace the
// previous export's files together. Only Eigen and the standard library appear here: PCL, OctoMap and
// Open3D stay inside export/*.cpp.
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/config.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/map/map_data.h"

namespace voom {

enum class ExportProduct { kSparse, kDense, kOctomap, kEllipsoids, kTsdf };

// "sparse", "dense", ...
const char* ExportProductName(ExportProduct product);
// Comma-separated list ("sparse,dense", "all"); order is kept, duplicates dropped.
// Throws ConfigError naming an unknown entry.
std::vector<ExportProduct> ParseExportProducts(const std::string& list);
std::vector<ExportProduct> AllExportProducts();
// The file names a product writes ("sparse.pcd", "sparse.ply", ...).
std::vector<std::string> ExportProductFiles(ExportProduct product);

struct ExportOptions {
  // Keyframe depth (dense, octomap, tsdf): readings outside [min_depth, max_depth] metres
  // (depth along the optical axis) are ignored: the Kinect's error grows with z^2, so far
  // readings would smear surfaces.
  double min_depth = 0.3;
  double max_depth = 4.0;
  // Every pixel_stride-th pixel in u and v is back-projected (dense, octomap). 2 keeps a
  // point every ~4 mm at 1 m on a 525 px focal length, finer than the default voxel.
  int pixel_stride = 2;
  // Dense cloud voxel edge (metres): each keyframe's points are averaged per voxel first,
  // then the keyframes are fused with the same grid.
  double dense_voxel = 0.01;
  // Dense cloud: label every point with the object it falls in (pcl::PointXYZRGBL):
  // label = object id + 1, 0 = no object (ids start at 0, so +1 keeps 0 free).
  // "Falls in" means inside the object's ellipsoid grown by label_margin on each axis,
  // since reconstructed surface points lie on the ellipsoid, half of them just outside.
  bool label_objects = false;
  double label_margin = 0.02;
  // OctoMap leaf size (metres) and ray length limit (metres, from the sensor origin;
  // endpoints beyond it only clear space up to it, as octomap_server does).
  double octomap_resolution = 0.05;
  double octomap_max_range = 4.0;
  // TSDF voxel edge and truncation distance (metres), Open3D ScalableTSDFVolume.
  double tsdf_voxel = 0.01;
  double tsdf_sdf_trunc = 0.04;
  // Ellipsoid mesh resolution: UV sphere with `slices` meridians and `stacks` bands.
  int ellipsoid_slices = 32;
  int ellipsoid_stacks = 16;
  // OpenMP threads for Open3D's TSDF integration and OctoMap's ray casting; 0 = OpenMP's
  // default (one per core). On a machine shared with other jobs, 1 avoids OpenMP's
  // busy-waiting threads stalling each other (measured: TSDF 468 s with the default vs
  // 36 s with 1 thread at a load of 14 on 2 cores).
  int threads = 0;
  // Progress bars on stderr.
  bool show_progress = true;

  // Throws ConfigError naming the first unusable option.
  void Check() const;
};

struct ProductReport {
  ExportProduct product = ExportProduct::kSparse;
  std::vector<std::string> files;  // written, absolute or as given
  double seconds = 0;               // wall clock
  double cpu_seconds = 0;           // process CPU time (all threads)
  std::string summary;             // e.g. "1234567 points -> 345678 voxels"
};

// Dense products from any trajectory (`voom export --poses`): TUM poses (world_from_cam)
// are looked up at each frame's colour timestamp with PoseAt (interpolated, within max_dt).
struct PoseSubstitution {
  size_t replaced = 0;  // keyframes / frames that got a pose
  size_t dropped = 0;   // without a pose within max_dt: left out
};
// Every keyframe of `map` takes the trajectory's pose; keyframes without one are removed.
// Throws InputError naming `trajectory_path` when the trajectory is empty or matches no
// keyframe, or holds a non-finite pose.
PoseSubstitution ReplaceKeyframePoses(const std::vector<StampedPose>& trajectory, const std::string& trajectory_path,
                                      double max_dt, MapData* map);
// A map with one keyframe per `frame_step`-th frame of the sequence that has a pose (no map
// points or objects), camera and depth factor from `config`; sequence_dir = the sequence's.
// Throws InputError as above.
MapData MapFromSequence(const TumSequence& sequence, const SystemConfig& config,
                        const std::vector<StampedPose>& trajectory, const std::string& trajectory_path,
                        double max_dt, int frame_step, PoseSubstitution* substitution);

// Dense products of every tracked frame at voom's own poses (`voom export --frames all`):
// map->keyframes becomes every `frame_step`-th of the map's tracked frames (pose and image
// paths only; the depth products read nothing else of a keyframe). Map points and objects
// stay, in the same frame. Throws InputError when the map holds no tracked frames.
void UseTrackedFrames(int frame_step, MapData* map);

// The sequence folder holding the keyframe images: `override_dir` when not empty, else
// the map's sequence_dir. Throws InputError when it does not exist.
std::string ResolveSequenceDir(const MapData& map, const std::string& override_dir);

// Checks that every keyframe's colour and depth image exists before anything is
// written. Throws InputError naming the first missing file and the keyframe.
void CheckKeyframeImages(const MapData& map, const std::string& sequence_dir);

// A rough size of the products' files in bytes, for the free-space check before any work
// (points, pixels and objects times a typical size per item; not a bound).
std::uintmax_t EstimateExportBytes(const MapData& map, const std::vector<ExportProduct>& products,
                                   const ExportOptions& options);

// Runs the products in order into out_dir (created when missing). `sequence_dir` is
// only needed (and checked) for dense, octomap and tsdf.
std::vector<ProductReport> ExportMap(const MapData& map, const std::string& sequence_dir,
                                     const std::string& out_dir,
                                     const std::vector<ExportProduct>& products,
                                     const ExportOptions& options);

// The products one by one (same files as above, in out_dir). They return a summary line.
std::string ExportSparseCloud(const MapData& map, const std::string& out_dir);
std::string ExportDenseCloud(const MapData& map, const std::string& sequence_dir,
                             const std::string& out_dir, const ExportOptions& options);
std::string ExportOctomap(const MapData& map, const std::string& sequence_dir,
                          const std::string& out_dir, const ExportOptions& options);
std::string ExportEllipsoids(const MapData& map, const std::string& out_dir,
                             const ExportOptions& options);
std::string ExportTsdfMesh(const MapData& map, const std::string& sequence_dir,
                           const std::string& out_dir, const ExportOptions& options);

}  // namespace voom
