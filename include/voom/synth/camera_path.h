#pragma once
// Hand-held-like camera paths around the desk of the default scene, as smooth functions
// of time (sums of sinusoids), so any frame count or rate samples the same path.
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/rigid3.h"

namespace voom::synth {

enum class Preset { kEasy, kHard, kRevisit };

// "easy" | "hard" | "revisit"; throws ConfigError otherwise.
Preset ParsePreset(const std::string& name);
const char* PresetName(Preset preset);

// Camera pose (world_from_cam, OpenCV camera axes: x right, y down, z forward) at time
// `seconds` from the start.
//  easy: a closed loop in front of the desk (azimuth +-17 deg, distance 1.1-1.9 m)
//        repeating every 6 s, ~0.45 m/s, < 25 deg/s.
//  hard: orbits the whole desk (one lap every ~21 s) with distance and height changes,
//        stronger hand shake, ~0.5 m/s, < 40 deg/s.
//  revisit: 24 s. Phase A (0-4 s) a slow loop in front of the desk seen from the -y side;
//        then the look direction makes one full turn to the left about the vertical
//        (4-21 s, up to ~0.8 rad/s with the shake, fastest near the desk, slowest facing
//        the walls) while the eye walks a 0.3 m circle: phase B, about 8-16.5 s, sees only
//        walls and floor (no object in view; nearest surface ~0.67 m); phase C turns back
//        to the desk (in view again from ~18 s) through walls not seen on the way out and
//        ends (21-24 s) on the phase-A loop, within ~0.2 m and 10 deg of a phase-A view.
// The seed shifts the phases of the hand-shake terms.
Rigid3 CameraPose(Preset preset, uint64_t seed, double seconds);

// Period after which the nominal path (without hand shake) repeats, seconds; revisit: its
// whole length (24 s; the path does not repeat).
double PathPeriod(Preset preset);

// Revisit preset: fraction of the full turn of the look direction done at `seconds`,
// 0 before 4 s, 1 after 21 s, smooth (zero rate and acceleration at both ends).
double RevisitTurn(double seconds);

// Revisit preset with texture loss: how far the non-object surfaces have lost their
// texture at `seconds` (0 = full texture, 1 = lost), a smoothstep over 18.5-19.5 s, once
// the turn back has brought the desk objects into view.
double RevisitTextureLoss(double seconds);

// Poses of frames 0..frames-1 at `fps`.
std::vector<Rigid3> CameraPath(Preset preset, uint64_t seed, int frames, double fps);

// Rolling shutter: the poses of the `height` image rows of the frame whose middle row is
// exposed at `seconds`. Row y is exposed at seconds + RowExposureOffset(y, height, readout)
// (core/camera.h, the tracker's shear uses it too), so row height / 2 has the frame's pose.
std::vector<Rigid3> RowPoses(Preset preset, uint64_t seed, double seconds, double readout, int height);

}  // namespace voom::synth
