#pragma once
// Hand-held-like camera paths around the desk of the default scene, as smooth functions
// of time (sums of sinusoids), so any frame count or rate samples the same path.
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/rigid3.h"

namespace voom::synth {

enum class Preset { kEasy, kHard };

// "easy" | "hard"; throws ConfigError otherwise.
Preset ParsePreset(const std::string& name);
const char* PresetName(Preset preset);

// Camera pose (world_from_cam, OpenCV camera axes: x right, y down, z forward) at time
// `seconds` from the start.
//  easy: a closed loop in front of the desk (azimuth +-17 deg, distance 1.1-1.9 m)
//        repeating every 6 s, ~0.45 m/s, < 25 deg/s.
//  hard: orbits the whole desk (one lap every ~21 s) with distance and height changes,
//        stronger hand shake, ~0.5 m/s, < 40 deg/s.
// The seed shifts the phases of the hand-shake terms.
Rigid3 CameraPose(Preset preset, uint64_t seed, double seconds);

// Period after which the nominal path (without hand shake) repeats, seconds.
double PathPeriod(Preset preset);

// Poses of frames 0..frames-1 at `fps`.
std::vector<Rigid3> CameraPath(Preset preset, uint64_t seed, int frames, double fps);

}  // namespace voom::synth
