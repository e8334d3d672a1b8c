#include "voom/synth/camera_path.h"

#include <cmath>

#include "random.h"
#include "voom/core/camera.h"
#include "voom/core/error.h"

namespace voom::synth {

namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kHalfPi = 1.5707963267948966;
constexpr double kEasyPeriod = 6.0;      // s per loop
constexpr double kHardOrbitRate = 0.30;  // rad/s of azimuth
// Revisit: the look direction makes one full turn about the vertical between these times.
constexpr double kRevisitTurnStart = 4.0, kRevisitTurnEnd = 21.0;
constexpr double kRevisitDuration = 24.0;
// Texture loss of the starved revisit: fades in over this interval of phase C.
constexpr double kRevisitFadeStart = 18.5, kRevisitFadeEnd = 19.5;
// Turn profile: rate ~ sin^2(pi s) (1 + b cos^2(pi s)); b > 0 turns faster near the desk
// and slower facing the walls, which lengthens the stretch without objects in view.
constexpr double kRevisitTurnShape = 6.0;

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
  const double g = preset == Preset::kHard ? 1.8 : (preset == Preset::kRevisit ? 1.3 : 1.0);  // hand-shake gain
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

// Fraction u in [0, 1] of the revisit turn done at normalised time s in [0, 1]: the
// integral of sin^2(pi s) (1 + b cos^2(pi s)), normalised. With sin^2 = (1 - cos 2x) / 2 and
// sin^2 cos^2 = (1 - cos 4x) / 8 (x = pi s) it is
//   [s / 2 - sin(2x) / (4 pi) + b (s / 8 - sin(4x) / (32 pi))] / (1 / 2 + b / 8),
// so the turn starts and ends with zero rate and zero angular acceleration.
double RevisitTurnFraction(double s) {
  if (s <= 0) return 0;
  if (s >= 1) return 1;
  constexpr double kPi = kTwoPi / 2, b = kRevisitTurnShape;
  const double x = kPi * s;
  const double integral =
      s / 2 - std::sin(2 * x) / (4 * kPi) + b * (s / 8 - std::sin(4 * x) / (32 * kPi));
  return integral / (0.5 + b / 8);
}

}  // namespace

double RevisitTurn(double seconds) {
  return RevisitTurnFraction((seconds - kRevisitTurnStart) / (kRevisitTurnEnd - kRevisitTurnStart));
}

double RevisitTextureLoss(double seconds) {
  const double s = (seconds - kRevisitFadeStart) / (kRevisitFadeEnd - kRevisitFadeStart);
  if (s <= 0) return 0;
  if (s >= 1) return 1;
  return s * s * (3 - 2 * s);
}

Preset ParsePreset(const std::string& name) {
  if (name == "easy") return Preset::kEasy;
  if (name == "hard") return Preset::kHard;
  if (name == "revisit") return Preset::kRevisit;
  throw ConfigError("synth: unknown preset '" + name + "' (expected easy, hard or revisit)");
}

const char* PresetName(Preset preset) {
  switch (preset) {
    case Preset::kEasy:
      return "easy";
    case Preset::kHard:
      return "hard";
    case Preset::kRevisit:
      return "revisit";
  }
  return "easy";
}

double PathPeriod(Preset preset) {
  switch (preset) {
    case Preset::kEasy:
      return kEasyPeriod;
    case Preset::kHard:
      return kTwoPi / kHardOrbitRate;
    case Preset::kRevisit:
      return kRevisitDuration;
  }
  return kEasyPeriod;
}

Rigid3 CameraPose(Preset preset, uint64_t seed, double t) {
  // Shakes depend only on (preset, seed); rebuilding them per call keeps this a pure
  // function and costs ~1 us.
  const ShakeSet shake = MakeShakes(preset, seed);
  Eigen::Vector3d eye, target;
  if (preset != Preset::kHard) {
    // Loop in (azimuth, distance): along-track and radial speeds are in quadrature, so the
    // speed stays within ~0.3-0.6 m/s instead of stopping at turning points. Revisit: a
    // slower, smaller loop (it keeps the camera moving; the turn below does the rest).
    const bool easy = preset == Preset::kEasy;
    const double w = kTwoPi / kEasyPeriod;
    const double azimuth = -kHalfPi + (easy ? 0.30 : 0.12) * std::sin(w * t);
    const double radius = (easy ? 1.5 : 1.45) + (easy ? 0.4 : 0.12) * std::cos(w * t);
    const double height = 1.30 + (easy ? 0.08 : 0.05) * std::sin(2 * w * t);
    eye = {radius * std::cos(azimuth), radius * std::sin(azimuth), height};
    target = {(easy ? 0.10 : 0.08) * std::sin(w * t), 0.05 * std::cos(w * t), 0.82};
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
  if (preset == Preset::kRevisit) {
    // One full turn of the look direction about the vertical: the camera looks at the
    // desk, turns left over the -x wall, the -y wall behind it and the +x wall, and comes
    // back to the desk, turning on through new walls instead of retracing. Meanwhile the
    // eye walks a circle of radius kWalk that starts and ends on the loop, leaning towards
    // where it looks (so the walls stay within ~0.7-3 m).
    const double psi = kTwoPi * RevisitTurn(t);
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    constexpr double kWalk = 0.30;  // m
    const Eigen::Vector3d look = turn * (target - eye);
    // Look direction at psi is about R(psi) e_y (the loop faces +y): walk kWalk (R(psi) - I) e_y.
    eye += kWalk * (turn * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitY());
    target = eye + look;
  }
  return Rigid3(LookAt(eye, target, shake.roll(t)), eye);
}

std::vector<Rigid3> CameraPath(Preset preset, uint64_t seed, int frames, double fps) {
  std::vector<Rigid3> path;
  path.reserve(frames > 0 ? frames : 0);
  for (int i = 0; i < frames; ++i) path.push_back(CameraPose(preset, seed, i / fps));
  return path;
}

std::vector<Rigid3> RowPoses(Preset preset, uint64_t seed, double seconds, double readout, int height) {
  std::vector<Rigid3> poses;
  poses.reserve(height > 0 ? height : 0);
  for (int y = 0; y < height; ++y)
    poses.push_back(CameraPose(preset, seed, seconds + RowExposureOffset(y, height, readout)));
  return poses;
}

}  // namespace voom::synth
