#include "voom/synth/camera_path.h"

#include <cmath>

#include "random.h"
#include "voom/core/error.h"

namespace voom::synth {

namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kHalfPi = 1.5707963267948966;
constexpr double kEasyPeriod = 6.0;      // s per loop
constexpr double kHardOrbitRate = 0.30;  // rad/s of azimuth

// A sum of sinusoids with seed-dependent phases: smooth (all derivatives bounded by
// sum amp_k (2 pi f_k)^n) and never periodic at the path period, like a hand.
struct Shake {
  double amp[3];
  double freq[3];
  double phase[3];
  double operator()(double t) const {
    double sum = 0;
    for (int k = 0; k < 3; ++k) sum += amp[k] * std::sin(kTwoPi * freq[k] * t + phase[k]);
    return sum;
  }
};

Shake MakeShake(Rng& rng, double a0, double a1, double a2, double f0, double f1, double f2) {
  Shake s{{a0, a1, a2}, {f0, f1, f2}, {0, 0, 0}};
  for (int k = 0; k < 3; ++k) {
    s.freq[k] *= rng.Uniform(0.9, 1.1);
    s.phase[k] = rng.Uniform(0, kTwoPi);
  }
  return s;
}

struct ShakeSet {
  Shake position[3];
  Shake target[3];
  Shake roll;
};

ShakeSet MakeShakes(Preset preset, uint64_t seed) {
  Rng rng(HashCombine(seed, 0xca3e7a, uint64_t(preset)));
  ShakeSet s;
  const double g = preset == Preset::kHard ? 1.8 : 1.0;  // hand-shake gain
  for (int i = 0; i < 3; ++i) s.position[i] = MakeShake(rng, 0.010 * g, 0.006 * g, 0.003 * g, 0.45, 1.1, 2.1);
  for (int i = 0; i < 3; ++i) s.target[i] = MakeShake(rng, 0.035 * g, 0.015 * g, 0.006 * g, 0.21, 0.6, 1.4);
  s.roll = MakeShake(rng, 0.04 * g, 0.02 * g, 0.006 * g, 0.17, 0.45, 1.2);
  return s;
}

// Look-at rotation with OpenCV axes: z towards the target, x = z x up (right), y = z x x
// (down); then a roll about z.
Eigen::Matrix3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double roll) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = x;
  world_from_cam.col(1) = y;
  world_from_cam.col(2) = z;
  return world_from_cam * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

}  // namespace

Preset ParsePreset(const std::string& name) {
  if (name == "easy") return Preset::kEasy;
  if (name == "hard") return Preset::kHard;
  throw ConfigError("synth: unknown preset '" + name + "' (expected easy or hard)");
}

const char* PresetName(Preset preset) { return preset == Preset::kHard ? "hard" : "easy"; }

double PathPeriod(Preset preset) { return preset == Preset::kHard ? kTwoPi / kHardOrbitRate : kEasyPeriod; }

Rigid3 CameraPose(Preset preset, uint64_t seed, double t) {
  // Shakes depend only on (preset, seed); rebuilding them per call keeps this a pure
  // function and costs ~1 us.
  const ShakeSet shake = MakeShakes(preset, seed);
  Eigen::Vector3d eye, target;
  if (preset == Preset::kEasy) {
    // Loop in (azimuth, distance): along-track and radial speeds are in quadrature, so the
    // speed stays within ~0.3-0.6 m/s instead of stopping at turning points.
    const double w = kTwoPi / kEasyPeriod;
    const double azimuth = -kHalfPi + 0.30 * std::sin(w * t);
    const double radius = 1.5 + 0.4 * std::cos(w * t);
    const double height = 1.30 + 0.08 * std::sin(2 * w * t);
    eye = {radius * std::cos(azimuth), radius * std::sin(azimuth), height};
    target = {0.10 * std::sin(w * t), 0.05 * std::cos(w * t), 0.82};
  } else {
    const double period = kTwoPi / kHardOrbitRate;
    const double w = kTwoPi / period;
    // Harmonics of the lap frequency, so the nominal path closes after one lap.
    const double azimuth = -kHalfPi + kHardOrbitRate * t;
    const double radius = 1.55 + 0.25 * std::sin(2 * w * t);
    const double height = 1.35 + 0.15 * std::sin(3 * w * t + 0.5);
    eye = {radius * std::cos(azimuth), radius * std::sin(azimuth), height};
    target = {0.15 * std::sin(2 * w * t), 0.10 * std::sin(3 * w * t), 0.82};
  }
  for (int i = 0; i < 3; ++i) {
    eye[i] += shake.position[i](t);
    target[i] += shake.target[i](t);
  }
  return Rigid3(LookAt(eye, target, shake.roll(t)), eye);
}

std::vector<Rigid3> CameraPath(Preset preset, uint64_t seed, int frames, double fps) {
  std::vector<Rigid3> path;
  path.reserve(frames > 0 ? frames : 0);
  for (int i = 0; i < frames; ++i) path.push_back(CameraPose(preset, seed, i / fps));
  return path;
}

}  // namespace voom::synth
