// Export orchestration: options, product list, sequence folder, timing. The products
// themselves live in one translation unit per library (pcl_clouds.cpp,
// octomap_export.cpp, tsdf_export.cpp) to keep the heavy headers apart.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"
#include "voom/export/ellipsoid_mesh.h"
#include "voom/export/export.h"
#include "voom/export/keyframe_depth.h"

namespace voom {

namespace fs = std::filesystem;

const char* ExportProductName(ExportProduct product) {
  switch (product) {
    case ExportProduct::kSparse: return "sparse";
    case ExportProduct::kDense: return "dense";
    case ExportProduct::kOctomap: return "octomap";
    case ExportProduct::kEllipsoids: return "ellipsoids";
    case ExportProduct::kTsdf: return "tsdf";
  }
  return "?";
}

std::vector<ExportProduct> AllExportProducts() {
  return {ExportProduct::kSparse, ExportProduct::kDense, ExportProduct::kOctomap,
          ExportProduct::kEllipsoids, ExportProduct::kTsdf};
}

std::vector<std::string> ExportProductFiles(ExportProduct product) {
  switch (product) {
    case ExportProduct::kSparse: return {"sparse.pcd", "sparse.ply"};
    case ExportProduct::kDense: return {"dense.pcd", "dense.ply"};
    case ExportProduct::kOctomap: return {"octomap.bt", "octomap_color.ot"};
    case ExportProduct::kEllipsoids: return {"ellipsoids.ply", "ellipsoids.obj", "ellipsoids.mtl"};
    case ExportProduct::kTsdf: return {"tsdf_mesh.ply"};
  }
  return {};
}

std::uintmax_t EstimateExportBytes(const MapData& map, const std::vector<ExportProduct>& products,
                                   const ExportOptions& options) {
  const double stride = std::max(1, options.pixel_stride);
  // Back-projected pixels of all keyframes; voxel fusion of overlapping views keeps roughly a tenth.
  const double pixels = double(map.keyframes.size()) * std::max(0, map.camera.width) / stride *
                        std::max(0, map.camera.height) / stride;
  double bytes = 0;
  for (ExportProduct product : products) {
    switch (product) {
      case ExportProduct::kSparse: bytes += double(map.points.size()) * 2 * 32; break;
      case ExportProduct::kDense: bytes += pixels / 10 * 2 * 20; break;
      case ExportProduct::kOctomap: bytes += pixels / 100 * 2 * 16; break;
      case ExportProduct::kEllipsoids:
        bytes += double(map.objects.size()) * (2.0 + double(options.ellipsoid_stacks) * options.ellipsoid_slices) *
                 3 * 40;
        break;
      case ExportProduct::kTsdf: bytes += pixels / 10 * 30; break;
    }
  }
  return std::uintmax_t(std::min(bytes, 1e15)) + (1u << 20);
}

std::vector<ExportProduct> ParseExportProducts(const std::string& list) {
  std::vector<ExportProduct> products;
  const auto add = [&](ExportProduct p) {
    for (ExportProduct q : products) {
      if (q == p) return;
    }
    products.push_back(p);
  };
  std::stringstream stream(list);
  std::string item;
  while (std::getline(stream, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item.empty()) continue;
    if (item == "all") {
      for (ExportProduct p : AllExportProducts()) add(p);
      continue;
    }
    bool found = false;
    for (ExportProduct p : AllExportProducts()) {
      if (item == ExportProductName(p)) {
        add(p);
        found = true;
      }
    }
    if (!found) {
      throw ConfigError("--what: unknown product '" + item +
                        "' (choose from sparse, dense, octomap, ellipsoids, tsdf, all)");
    }
  }
  if (products.empty()) throw ConfigError("--what: no product given");
  return products;
}

void ExportOptions::Check() const {
  const auto positive = [](double value, const char* name) {
    if (!(std::isfinite(value) && value > 0)) {
      throw ConfigError(std::string("export option ") + name + " must be a positive number");
    }
  };
  positive(min_depth, "--min-depth");
  positive(max_depth, "--max-depth");
  if (!(max_depth > min_depth)) throw ConfigError("export options: --max-depth must exceed --min-depth");
  if (pixel_stride < 1 || pixel_stride > 64) throw ConfigError("export option --stride must be 1..64");
  positive(dense_voxel, "--voxel");
  if (!(std::isfinite(label_margin) && label_margin >= 0)) {
    throw ConfigError("export option --label-margin must be >= 0");
  }
  positive(octomap_resolution, "--octomap-resolution");
  positive(octomap_max_range, "--octomap-max-range");
  positive(tsdf_voxel, "--tsdf-voxel");
  positive(tsdf_sdf_trunc, "--tsdf-trunc");
  if (tsdf_sdf_trunc < tsdf_voxel) {
    throw ConfigError("export option --tsdf-trunc must be at least one TSDF voxel (--tsdf-voxel)");
  }
  if (threads < 0) throw ConfigError("export option --threads must be >= 0");
  if (ellipsoid_slices < 3 || ellipsoid_stacks < 2) {
    throw ConfigError("export options: ellipsoid meshes need >= 3 slices and >= 2 stacks");
  }
  // Cell budgets: the number of cells along the longest ray bounds the work and memory of the
  // grids (OctoMap leaves and TSDF voxels grow with its cube); 2048 cells is 2.4 mm over 5 m.
  constexpr double kMaxCellsAlongRange = 2048;
  if (octomap_max_range / octomap_resolution > kMaxCellsAlongRange) {
    throw ConfigError("export option --octomap-resolution " + std::to_string(octomap_resolution) +
                      " m gives more than 2048 cells over --octomap-max-range " + std::to_string(octomap_max_range) +
                      " m; use a coarser resolution or a shorter range");
  }
  if (max_depth / tsdf_voxel > kMaxCellsAlongRange) {
    throw ConfigError("export option --tsdf-voxel " + std::to_string(tsdf_voxel) + " m gives more than 2048 voxels over " +
                      "--max-depth " + std::to_string(max_depth) + " m; use larger voxels or a smaller --max-depth");
  }
  if (ellipsoid_slices > 1024 || ellipsoid_stacks > 1024) {
    throw ConfigError("export options: --ellipsoid-slices and --ellipsoid-stacks must be at most 1024 "
                      "(a million triangles per object)");
  }
}

std::string ResolveSequenceDir(const MapData& map, const std::string& override_dir) {
  const std::string dir = override_dir.empty() ? map.sequence_dir : override_dir;
  if (dir.empty()) {
    throw InputError(map.MessagePrefix() + "the map does not name its sequence folder; pass --sequence DIR");
  }
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(dir + ": sequence folder not found" +
                     (override_dir.empty() ? std::string(" (stored in the map; pass --sequence DIR)")
                                           : std::string()));
  }
  return dir;
}

void CheckKeyframeImages(const MapData& map, const std::string& sequence_dir) {
  if (map.keyframes.empty()) throw InputError(map.MessagePrefix() + "the map has no keyframes: nothing to fuse");
  std::error_code ec;
  for (const KeyframeData& keyframe : map.keyframes) {
    for (const std::string& path :
         {KeyframeColorPath(sequence_dir, keyframe), KeyframeDepthPath(sequence_dir, keyframe)}) {
      if (!fs::is_regular_file(path, ec)) {
        throw InputError(path + ": image of keyframe " + std::to_string(keyframe.id) +
                         " not found (sequence folder " + sequence_dir + ")");
      }
    }
    if (!keyframe.world_from_cam.IsFinite()) {
      throw InputError(map.MessagePrefix() + "keyframe " + std::to_string(keyframe.id) + ": pose is not finite");
    }
  }
}

std::string ExportEllipsoids(const MapData& map, const std::string& out_dir,
                             const ExportOptions& options) {
  const size_t n = WriteEllipsoidMeshes(map, (fs::path(out_dir) / "ellipsoids.ply").string(),
                                        (fs::path(out_dir) / "ellipsoids.obj").string(),
                                        options.ellipsoid_slices, options.ellipsoid_stacks);
  const size_t per_object = 2 + size_t(options.ellipsoid_stacks - 1) * options.ellipsoid_slices;
  return std::to_string(n) + " objects, " + std::to_string(n * per_object) + " vertices";
}

std::vector<ProductReport> ExportMap(const MapData& map, const std::string& sequence_dir,
                                     const std::string& out_dir,
                                     const std::vector<ExportProduct>& products,
                                     const ExportOptions& options) {
  options.Check();
  map.camera.Check(map.source.empty() ? "map camera" : map.source + " (the map's camera)");
  bool needs_images = false;
  for (ExportProduct p : products) {
    needs_images |= p == ExportProduct::kDense || p == ExportProduct::kOctomap || p == ExportProduct::kTsdf;
  }
  // Fail before writing anything: a missing image found after an hour-long export would
  // waste the products already done only if the user had to re-run them.
  if (needs_images) CheckKeyframeImages(map, sequence_dir);
  EnsureDirectory(out_dir);
  if (options.threads > 0) {
    // Open3D sizes its parallel loops by the physical core count unless OMP_NUM_THREADS
    // is set (utility::EstimateMaxThreads), so the setting has to go through the
    // environment as well as the OpenMP runtime.
    setenv("OMP_NUM_THREADS", std::to_string(options.threads).c_str(), 1);
    omp_set_num_threads(options.threads);
  }

  std::vector<ProductReport> reports;
  for (ExportProduct product : products) {
    ProductReport report;
    report.product = product;
    const auto start = std::chrono::steady_clock::now();
    const std::clock_t cpu_start = std::clock();
    switch (product) {
      case ExportProduct::kSparse:
        report.summary = ExportSparseCloud(map, out_dir);
        break;
      case ExportProduct::kDense:
        report.summary = ExportDenseCloud(map, sequence_dir, out_dir, options);
        break;
      case ExportProduct::kOctomap:
        report.summary = ExportOctomap(map, sequence_dir, out_dir, options);
        break;
      case ExportProduct::kEllipsoids:
        report.summary = ExportEllipsoids(map, out_dir, options);
        break;
      case ExportProduct::kTsdf:
        report.summary = ExportTsdfMesh(map, sequence_dir, out_dir, options);
        break;
    }
    for (const std::string& name : ExportProductFiles(product))
      report.files.push_back((fs::path(out_dir) / name).string());
    report.seconds = MillisecondsSince(start) / 1000.0;
    report.cpu_seconds = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    reports.push_back(std::move(report));
  }
  return reports;
}

}  // namespace voom
