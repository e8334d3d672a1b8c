#include "voom/viewer/snapshot.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include "voom/core/atomic_file.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"
#include "voom/viewer/bitmap_font.h"
#include "voom/viewer/ply_reader.h"

namespace voom::viewer {

namespace {

constexpr Rgb kEstimateColor = {225, 80, 20};
constexpr Rgb kGroundTruthColor = {20, 150, 60};
constexpr Rgb kFrustumColor = {40, 90, 210};
// Ground-truth poses further than this from any estimated timestamp are not matched
// (the TUM tools' default association window).
constexpr double kMaxAssociationDt = 0.02;

Eigen::Vector3f F(const Eigen::Vector3d& v) { return v.cast<float>(); }

Rgb HsvToRgb(double h, double s, double v) {
  const double c = v * s, hp = std::fmod(h, 360.0) / 60.0, x = c * (1 - std::fabs(std::fmod(hp, 2.0) - 1));
  double r = 0, g = 0, b = 0;
  if (hp < 1) r = c, g = x;
  else if (hp < 2) r = x, g = c;
  else if (hp < 3) g = c, b = x;
  else if (hp < 4) g = x, b = c;
  else if (hp < 5) r = x, b = c;
  else r = c, b = x;
  const double m = v - c;
  auto to8 = [m](double u) { return static_cast<uint8_t>(std::lround(255.0 * (u + m))); };
  return {to8(r), to8(g), to8(b)};
}

// Any unit vector perpendicular to `n`.
Eigen::Vector3d Perpendicular(const Eigen::Vector3d& n) {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  if (std::fabs(n.x()) > std::fabs(n.y())) axis = Eigen::Vector3d::UnitY();
  if (std::fabs(n.dot(axis)) > std::fabs(n.z())) axis = Eigen::Vector3d::UnitZ();
  return (axis - axis.dot(n) * n).normalized();
}

// Value at `fraction` of the sorted sample (nearest rank), on a copy.
double Quantile(std::vector<double> v, double fraction) {
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(fraction * static_cast<double>(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

// Maps the ground truth into the map frame: positions matched by timestamp, then the
// SE(3) least-squares alignment (Umeyama without scale). Fewer than 3 matches: as given.
std::vector<Eigen::Vector3d> AlignGroundTruth(const std::vector<StampedPose>& groundtruth,
                                              const std::vector<StampedPose>& estimate) {
  std::vector<Eigen::Vector3d> gt_positions;
  for (const auto& p : groundtruth) gt_positions.push_back(p.world_from_cam.translation());
  std::vector<StampedPose> sorted_gt = groundtruth;
  std::sort(sorted_gt.begin(), sorted_gt.end(),
            [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  std::vector<Eigen::Vector3d> from, to;
  for (const auto& e : estimate) {
    auto it = std::lower_bound(sorted_gt.begin(), sorted_gt.end(), e.timestamp,
                               [](const StampedPose& p, double t) { return p.timestamp < t; });
    const StampedPose* best = nullptr;
    for (auto c : {it, it == sorted_gt.begin() ? it : std::prev(it)}) {
      if (c == sorted_gt.end()) continue;
      if (best == nullptr || std::fabs(c->timestamp - e.timestamp) < std::fabs(best->timestamp - e.timestamp)) {
        best = &*c;
      }
    }
    if (best != nullptr && std::fabs(best->timestamp - e.timestamp) <= kMaxAssociationDt) {
      from.push_back(best->world_from_cam.translation());
      to.push_back(e.world_from_cam.translation());
    }
  }
  if (from.size() < 3) {
    spdlog::warn("render: only {} ground-truth poses match the estimate in time; drawing the ground truth "
                 "unaligned", from.size());
    return gt_positions;
  }
  Eigen::Matrix3Xd src(3, from.size()), dst(3, to.size());
  for (size_t i = 0; i < from.size(); ++i) {
    src.col(static_cast<long>(i)) = from[i];
    dst.col(static_cast<long>(i)) = to[i];
  }
  const Eigen::Matrix4d map_from_gt = Eigen::umeyama(src, dst, false);
  for (auto& p : gt_positions) p = (map_from_gt * p.homogeneous()).head<3>();
  return gt_positions;
}

// Camera basis in world coordinates for viewing direction `z` with image-down `down`:
// returns cam_from_world placed at `eye`. OpenCV axes: x = y cross z.
Rigid3 LookFrom(const Eigen::Vector3d& eye, const Eigen::Vector3d& z, const Eigen::Vector3d& down) {
  const Eigen::Vector3d zn = z.normalized();
  const Eigen::Vector3d y = (down - down.dot(zn) * zn).normalized();
  const Eigen::Vector3d x = y.cross(zn);
  Eigen::Matrix3d cam_from_world_rotation;
  cam_from_world_rotation.row(0) = x.transpose();
  cam_from_world_rotation.row(1) = y.transpose();
  cam_from_world_rotation.row(2) = zn.transpose();
  return Rigid3(cam_from_world_rotation, -(cam_from_world_rotation * eye));
}

struct Direction {
  Eigen::Vector3d z, down;
};

std::vector<Direction> PresetDirections(const PreparedScene& scene, const RenderOptions& options) {
  const Eigen::Vector3d up = scene.up, forward = scene.forward;
  const Eigen::Vector3d side = up.cross(forward);  // to the right when facing forward, up being up
  auto elevated = [&](double azimuth, double elevation) {
    const Eigen::Vector3d horizontal = std::cos(azimuth) * forward + std::sin(azimuth) * side;
    return Direction{std::cos(elevation) * horizontal - std::sin(elevation) * up, -up};
  };
  const double el = 30.0 * M_PI / 180.0;
  switch (options.view) {
    case ViewPreset::kTop: return {{-up, -forward}};
    case ViewPreset::kFront: return {{forward, -up}};
    case ViewPreset::kSide: return {{side, -up}};
    case ViewPreset::kIso: return {elevated(M_PI / 4, el)};
    case ViewPreset::kOrbit: {
      std::vector<Direction> out;
      for (int k = 0; k < options.orbit_frames; ++k) out.push_back(elevated(2.0 * M_PI * k / options.orbit_frames, el));
      return out;
    }
  }
  return {};
}

}  // namespace

ViewPreset ParseViewPreset(const std::string& name) {
  if (name == "top") return ViewPreset::kTop;
  if (name == "front") return ViewPreset::kFront;
  if (name == "side") return ViewPreset::kSide;
  if (name == "iso") return ViewPreset::kIso;
  if (name == "orbit") return ViewPreset::kOrbit;
  throw ConfigError("unknown view '" + name + "' (choose top, front, side, iso or orbit)");
}

ShowFlags ParseShowList(const std::string& list) {
  ShowFlags flags;
  flags.points = flags.objects = flags.keyframes = flags.trajectory = flags.dense = flags.legend = false;
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item == "points") flags.points = true;
    else if (item == "objects") flags.objects = true;
    else if (item == "keyframes") flags.keyframes = true;
    else if (item == "trajectory") flags.trajectory = true;
    else if (item == "dense") flags.dense = true;
    else if (item == "legend") flags.legend = true;
    else if (!item.empty()) {
      throw ConfigError("unknown --show item '" + item +
                        "' (choose from points, objects, keyframes, trajectory, dense, legend)");
    }
  }
  return flags;
}

Background ParseBackground(const std::string& name) {
  if (name == "white") return Background::kWhite;
  if (name == "dark") return Background::kDark;
  throw ConfigError("unknown background '" + name + "' (choose white or dark)");
}

void RenderOptions::Check() const {
  if (width < 16 || height < 16 || width > 16384 || height > 16384) {
    throw ConfigError("render size " + std::to_string(width) + "x" + std::to_string(height) +
                      " is out of range (16..16384)");
  }
  if (view == ViewPreset::kOrbit && (orbit_frames < 1 || orbit_frames > 3600)) {
    throw ConfigError("orbit frames must be in 1..3600, got " + std::to_string(orbit_frames));
  }
  if (!(point_size > 0 && point_size <= 64)) throw ConfigError("point size must be in (0, 64] pixels");
  if (!(line_width > 0 && line_width <= 64)) throw ConfigError("line width must be in (0, 64] pixels");
  if (!(fov_deg >= 5 && fov_deg <= 150)) throw ConfigError("field of view must be in [5, 150] degrees");
  if (!(outlier_fraction >= 0 && outlier_fraction < 0.5)) throw ConfigError("outlier fraction must be in [0, 0.5)");
  if (samples < 0 || samples > 64) throw ConfigError("MSAA samples must be in 0..64");
}

SceneExtras LoadSceneExtras(const RenderOptions& options) {
  SceneExtras extras;
  if (!options.trajectory_path.empty()) extras.trajectory = ReadTumTrajectory(options.trajectory_path);
  if (!options.groundtruth_path.empty()) extras.groundtruth = ReadTumTrajectory(options.groundtruth_path);
  if (!options.dense_path.empty()) extras.dense = ReadPly(options.dense_path);
  return extras;
}

Rgb CategoryColor(int category) {
  // Golden-ratio hue steps keep any handful of categories far apart on the colour wheel;
  // saturation and value alternate so neighbours in hue still differ.
  const int c = std::max(0, category);
  const double hue = std::fmod(20.0 + 360.0 * 0.6180339887498949 * c, 360.0);
  const double saturation = c % 2 == 0 ? 0.72 : 0.55;
  const double value = c % 3 == 0 ? 0.92 : 0.78;
  return HsvToRgb(hue, saturation, value);
}

PreparedScene PrepareScene(const MapData& map, const RenderOptions& options, const SceneExtras& extras) {
  options.Check();
  PreparedScene out;
  SceneGeometry& g = out.geometry;
  g.background = options.background == Background::kWhite ? Rgb{255, 255, 255} : Rgb{28, 30, 36};
  g.point_size_px = static_cast<float>(options.point_size);
  g.ellipsoid_wireframe = options.wireframe;
  const float line_px = static_cast<float>(std::max(1.0, options.line_width * options.height / 960.0));

  // Framing: points through per-axis quantiles (a few stray points must not shrink the
  // map to a dot), everything else in full.
  std::vector<double> axis_values[3];
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(HUGE_VAL), hi = Eigen::Vector3d::Constant(-HUGE_VAL);
  auto include = [&](const Eigen::Vector3d& p) {
    if (!p.allFinite()) return;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  auto add_robust = [&](const Eigen::Vector3d& p) {
    if (!p.allFinite()) return;
    for (int a = 0; a < 3; ++a) axis_values[a].push_back(p[a]);
  };

  if (options.show.points) {
    g.points.reserve(map.points.size());
    g.point_colors.reserve(map.points.size());
    for (const MapPointData& p : map.points) {
      if (!p.position.allFinite()) continue;
      g.points.push_back(F(p.position));
      g.point_colors.push_back({p.color[0], p.color[1], p.color[2]});
      add_robust(p.position);
    }
  }
  if (options.show.dense && !extras.dense.vertices.empty()) {
    g.meshes.push_back(extras.dense);
    for (const auto& v : extras.dense.vertices) add_robust(v.cast<double>());
  }

  std::map<int, int> category_counts;
  if (options.show.objects) {
    for (const ObjectData& o : map.objects) {
      if (!o.center.allFinite() || !o.axes.allFinite() || !o.rotation.coeffs().allFinite()) continue;
      EllipsoidInstance e;
      e.world_from_object = Rigid3(o.rotation, o.center);
      e.axes = o.axes.cwiseAbs().cwiseMax(1e-4);
      e.color = CategoryColor(o.category);
      g.ellipsoids.push_back(e);
      ++category_counts[o.category];
      // Axis-aligned box of the ellipsoid: half-extent_i = |R_i,:| . axes.
      const Eigen::Vector3d half = e.world_from_object.RotationMatrix().cwiseAbs() * e.axes;
      include(o.center - half);
      include(o.center + half);
    }
  }

  std::vector<const KeyframeData*> keyframes;
  for (const KeyframeData& kf : map.keyframes) {
    if (kf.world_from_cam.IsFinite()) keyframes.push_back(&kf);
  }
  std::sort(keyframes.begin(), keyframes.end(),
            [](const KeyframeData* a, const KeyframeData* b) { return a->timestamp < b->timestamp; });

  // World up: cameras are mostly held upright, so their -y axes agree on it. With no
  // keyframes (or cameras all over the place) fall back to -y of the first camera, which
  // is the map frame of an ORB-SLAM-style system.
  Eigen::Vector3d up_sum = Eigen::Vector3d::Zero(), forward_sum = Eigen::Vector3d::Zero();
  for (const KeyframeData* kf : keyframes) {
    const Eigen::Matrix3d r = kf->world_from_cam.RotationMatrix();
    up_sum += -r.col(1);
    forward_sum += r.col(2);
  }
  if (!keyframes.empty() && up_sum.norm() > 0.3 * static_cast<double>(keyframes.size())) {
    out.up = up_sum.normalized();
  }
  Eigen::Vector3d forward = forward_sum - forward_sum.dot(out.up) * out.up;
  out.forward = forward.norm() > 1e-6 ? forward.normalized() : Perpendicular(out.up);

  std::vector<StampedPose> estimate = extras.trajectory;
  if (estimate.empty()) {
    for (const KeyframeData* kf : keyframes) estimate.push_back({kf->timestamp, kf->world_from_cam});
  }
  if (options.show.trajectory) {
    for (const auto& p : estimate) include(p.world_from_cam.translation());
  }
  if (options.show.keyframes) {
    for (const KeyframeData* kf : keyframes) include(kf->world_from_cam.translation());
  }

  std::vector<Eigen::Vector3d> gt_positions;
  if (options.show.trajectory && !extras.groundtruth.empty()) {
    gt_positions = AlignGroundTruth(extras.groundtruth, estimate);
    for (const auto& p : gt_positions) include(p);
  }

  for (int a = 0; a < 3; ++a) {
    if (axis_values[a].empty()) continue;
    const double f = axis_values[a].size() >= 50 ? options.outlier_fraction : 0.0;
    lo[a] = std::min(lo[a], Quantile(axis_values[a], f));
    hi[a] = std::max(hi[a], Quantile(axis_values[a], 1.0 - f));
  }
  if (!(lo.array() <= hi.array()).all()) {
    lo = -Eigen::Vector3d::Ones();
    hi = Eigen::Vector3d::Ones();
  }
  // A flat or single-point scene still needs a volume to frame.
  const double extent = std::max((hi - lo).maxCoeff(), 0.2);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  out.box_min = centre.cwiseMin(lo).cwiseMin(centre - Eigen::Vector3d::Constant(0.05 * extent));
  out.box_max = centre.cwiseMax(hi).cwiseMax(centre + Eigen::Vector3d::Constant(0.05 * extent));

  if (options.show.keyframes && !keyframes.empty()) {
    // Frustums sized to the scene so they read at any map scale.
    PinholeCamera cam = map.camera;
    if (!(cam.fx > 0 && cam.fy > 0 && cam.width > 0 && cam.height > 0)) {
      cam.fx = cam.fy = 525;
      cam.width = 640;
      cam.height = 480;
      cam.cx = 319.5;
      cam.cy = 239.5;
    }
    const double depth = 0.04 * extent;
    Polyline frustums;
    frustums.strip = false;
    frustums.color = kFrustumColor;
    frustums.width_px = std::max(1.0f, 0.6f * line_px);
    for (const KeyframeData* kf : keyframes) {
      const Eigen::Vector3d apex = kf->world_from_cam.translation();
      Eigen::Vector3d corners[4];
      const double us[4] = {-0.5, cam.width - 0.5, cam.width - 0.5, -0.5};
      const double vs[4] = {-0.5, -0.5, cam.height - 0.5, cam.height - 0.5};
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d c((us[i] - cam.cx) / cam.fx * depth, (vs[i] - cam.cy) / cam.fy * depth, depth);
        corners[i] = kf->world_from_cam * c;
      }
      for (int i = 0; i < 4; ++i) {
        frustums.vertices.push_back(F(apex));
        frustums.vertices.push_back(F(corners[i]));
        frustums.vertices.push_back(F(corners[i]));
        frustums.vertices.push_back(F(corners[(i + 1) % 4]));
      }
    }
    g.lines.push_back(std::move(frustums));
  }
  if (options.show.trajectory) {
    if (estimate.size() >= 2) {
      Polyline path;
      path.color = kEstimateColor;
      path.width_px = line_px;
      for (const auto& p : estimate) path.vertices.push_back(F(p.world_from_cam.translation()));
      g.lines.push_back(std::move(path));
      out.legend.push_back({"estimate", kEstimateColor, true});
    }
    if (gt_positions.size() >= 2) {
      Polyline path;
      path.color = kGroundTruthColor;
      path.width_px = line_px;
      for (const auto& p : gt_positions) path.vertices.push_back(F(p));
      g.lines.push_back(std::move(path));
      out.legend.push_back({"ground truth", kGroundTruthColor, true});
    }
  }
  for (const auto& [category, count] : category_counts) {
    out.legend.push_back({CocoName(category) + " x" + std::to_string(count), CategoryColor(category), false});
  }
  std::ostringstream caption;
  caption << map.points.size() << " points  " << map.objects.size() << " objects  " << map.keyframes.size()
          << " keyframes";
  if (!extras.dense.vertices.empty() && options.show.dense) {
    caption << "  dense " << extras.dense.vertices.size() << " vertices";
  }
  out.caption = caption.str();
  return out;
}

std::vector<ViewCamera> PresetViews(const PreparedScene& scene, const RenderOptions& options) {
  ViewCamera base;
  base.width = options.width;
  base.height = options.height;
  base.fy = 0.5 * options.height / std::tan(0.5 * options.fov_deg * M_PI / 180.0);
  base.fx = base.fy;
  base.cx = 0.5 * (options.width - 1);
  base.cy = 0.5 * (options.height - 1);
  // The image keeps a margin; the legend sits in the top-left corner.
  const double margin = 0.9;
  const double tan_x = margin * 0.5 * options.width / base.fx, tan_y = margin * 0.5 * options.height / base.fy;
  const Eigen::Vector3d centre = 0.5 * (scene.box_min + scene.box_max);
  const double radius = 0.5 * (scene.box_max - scene.box_min).norm();
  std::vector<Eigen::Vector3d> corners;
  for (int i = 0; i < 8; ++i) {
    corners.emplace_back(i & 1 ? scene.box_max.x() : scene.box_min.x(), i & 2 ? scene.box_max.y() : scene.box_min.y(),
                         i & 4 ? scene.box_max.z() : scene.box_min.z());
  }
  const std::vector<Direction> directions = PresetDirections(scene, options);
  // Smallest distance from the centre at which every box corner is inside the margin:
  // corner q (relative to the centre) sits at depth q.z + D and must satisfy
  // |q.x| <= tan_x (q.z + D), |q.y| <= tan_y (q.z + D). One distance for all orbit frames
  // keeps the animation from breathing.
  double distance = 0;
  for (const Direction& d : directions) {
    const Rigid3 rotation_only = LookFrom(Eigen::Vector3d::Zero(), d.z, d.down);
    for (const auto& c : corners) {
      const Eigen::Vector3d q = rotation_only * (c - centre);
      distance = std::max({distance, std::fabs(q.x()) / tan_x - q.z(), std::fabs(q.y()) / tan_y - q.z(),
                           -q.z() + 0.1 * radius});
    }
  }
  std::vector<ViewCamera> views;
  for (const Direction& d : directions) {
    ViewCamera view = base;
    const Eigen::Vector3d eye = centre - distance * d.z.normalized();
    view.cam_from_world = LookFrom(eye, d.z, d.down);
    view.near_plane = std::max(1e-3, 0.02 * (distance - radius));
    view.near_plane = std::max(view.near_plane, 1e-3 * distance);
    view.far_plane = distance + 20.0 * radius;
    views.push_back(view);
  }
  return views;
}

void DrawLegend(cv::Mat& image, const PreparedScene& scene, const RenderOptions& options) {
  if (!options.show.legend) return;
  const bool dark = options.background == Background::kDark;
  const cv::Vec3b ink = dark ? cv::Vec3b(235, 235, 235) : cv::Vec3b(30, 30, 30);
  const int scale = std::max(1, image.rows / 480);
  const int line_height = (kGlyphHeight + 4) * scale;
  const int pad = 6 * scale;
  const int swatch = kGlyphHeight * scale;
  auto blend_box = [&](int x0, int y0, int x1, int y1) {
    // A translucent panel so the text stays readable over the scene.
    const cv::Vec3b panel = dark ? cv::Vec3b(20, 20, 20) : cv::Vec3b(250, 250, 250);
    for (int y = std::max(0, y0); y < std::min(image.rows, y1); ++y) {
      auto* row = image.ptr<cv::Vec3b>(y);
      for (int x = std::max(0, x0); x < std::min(image.cols, x1); ++x) {
        for (int c = 0; c < 3; ++c) row[x][c] = static_cast<uint8_t>((row[x][c] + 3 * panel[c]) / 4);
      }
    }
  };
  auto bgr = [](const Rgb& c) { return cv::Vec3b(c[2], c[1], c[0]); };
  // Many categories would run off the image: keep what fits above the caption.
  std::vector<PreparedScene::LegendEntry> legend = scene.legend;
  const int max_entries = std::max(1, (image.rows - 4 * pad - line_height) / line_height);
  if (static_cast<int>(legend.size()) > max_entries) {
    const size_t hidden = legend.size() - static_cast<size_t>(max_entries - 1);
    legend.resize(static_cast<size_t>(max_entries - 1));
    legend.push_back({"+" + std::to_string(hidden) + " more", dark ? Rgb{28, 30, 36} : Rgb{250, 250, 250}, false});
  }
  if (!legend.empty()) {
    int text_width = 0;
    for (const auto& e : legend) text_width = std::max(text_width, TextWidth(e.label, scale));
    const int x0 = pad, y0 = pad;
    const int w = pad + swatch * 2 + pad + text_width + pad;
    const int h = pad + line_height * static_cast<int>(legend.size()) - 4 * scale + pad;
    blend_box(x0, y0, x0 + w, y0 + h);
    int y = y0 + pad;
    for (const auto& e : legend) {
      const int sx = x0 + pad;
      const cv::Vec3b color = bgr(e.color);
      const int sw = e.line ? 2 * swatch : swatch;
      const int sy0 = e.line ? y + swatch / 2 - scale : y;
      const int sy1 = e.line ? y + swatch / 2 + scale : y + swatch;
      for (int yy = std::max(0, sy0); yy < std::min(image.rows, sy1); ++yy) {
        for (int xx = sx; xx < std::min(image.cols, sx + sw); ++xx) image.at<cv::Vec3b>(yy, xx) = color;
      }
      DrawText(image, e.label, x0 + pad + 2 * swatch + pad, y, scale, ink);
      y += line_height;
    }
  }
  if (!scene.caption.empty()) {
    const int y = image.rows - pad - kGlyphHeight * scale;
    const int w = TextWidth(scene.caption, scale);
    blend_box(pad, y - pad / 2, pad + w + pad, y + kGlyphHeight * scale + pad / 2);
    DrawText(image, scene.caption, pad + pad / 2, y, scale, ink);
  }
}

namespace {

RendererOptions RendererFor(const RenderOptions& options, int width, int height) {
  RendererOptions r;
  r.width = width;
  r.height = height;
  r.samples = options.samples;
  r.platform = options.platform;
  return r;
}

}  // namespace

std::vector<cv::Mat> RenderMapViews(const MapData& map, const RenderOptions& options, const SceneExtras& extras) {
  const PreparedScene scene = PrepareScene(map, options, extras);
  OffscreenRenderer renderer(RendererFor(options, options.width, options.height));
  renderer.SetScene(scene.geometry);
  std::vector<cv::Mat> images;
  for (const ViewCamera& view : PresetViews(scene, options)) {
    cv::Mat image = renderer.Render(view);
    DrawLegend(image, scene, options);
    images.push_back(image);
  }
  return images;
}

cv::Mat RenderMapFromCamera(const MapData& map, const RenderOptions& options, const ViewCamera& camera,
                            const SceneExtras& extras) {
  RenderOptions sized = options;
  sized.width = camera.width;
  sized.height = camera.height;
  const PreparedScene scene = PrepareScene(map, sized, extras);
  OffscreenRenderer renderer(RendererFor(sized, camera.width, camera.height));
  renderer.SetScene(scene.geometry);
  return renderer.Render(camera);
}

std::vector<std::string> SnapshotPaths(const RenderOptions& options, const std::string& out_path) {
  namespace fs = std::filesystem;
  const fs::path target(out_path);
  const std::string extension = target.has_extension() ? target.extension().string() : ".png";
  if (options.view != ViewPreset::kOrbit) return {target.has_extension() ? out_path : out_path + extension};
  std::vector<std::string> paths;
  for (int k = 0; k < options.orbit_frames; ++k) {
    char suffix[16];
    std::snprintf(suffix, sizeof suffix, "_%03d", k);
    paths.push_back((target.parent_path() / (target.stem().string() + suffix + extension)).string());
  }
  return paths;
}

SnapshotResult RenderSnapshot(const MapData& map, const RenderOptions& options, const std::string& out_path) {
  options.Check();
  namespace fs = std::filesystem;
  if (out_path.empty()) throw ConfigError("render: no output path");
  const SceneExtras extras = LoadSceneExtras(options);
  const fs::path target(out_path);
  const std::vector<std::string> paths = SnapshotPaths(options, out_path);
  if (target.has_parent_path()) EnsureDirectory(target.parent_path().string());

  SnapshotResult result;
  const auto start = std::chrono::steady_clock::now();
  const PreparedScene scene = PrepareScene(map, options, extras);
  OffscreenRenderer renderer(RendererFor(options, options.width, options.height));
  result.gl_renderer = renderer.context().renderer();
  renderer.SetScene(scene.geometry);
  const std::vector<ViewCamera> views = PresetViews(scene, options);
  // PNG level 3: within a few percent of the best size at a fraction of level 9's time.
  const std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, 3};
  for (size_t i = 0; i < views.size(); ++i) {
    cv::Mat image = renderer.Render(views[i]);
    DrawLegend(image, scene, options);
    const auto t1 = std::chrono::steady_clock::now();
    AtomicPath atomic(paths[i]);
    bool ok = false;
    try {
      ok = cv::imwrite(atomic.temp(), image, png_params);
    } catch (const cv::Exception& e) {
      throw OutputError(paths[i] + ": cannot write the image (" + e.what() + ")");
    }
    if (!ok) throw OutputError(paths[i] + ": cannot write the image");
    atomic.Commit();
    result.write_ms += MillisecondsSince(t1);
    result.written.push_back(paths[i]);
  }
  // Everything but PNG writing: scene preparation, context, upload, draws, readback.
  result.render_ms = MillisecondsSince(start) - result.write_ms;
  return result;
}

}  // namespace voom::viewer
