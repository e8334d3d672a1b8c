#!/usr/bin/env python3
"""Derive a "there and back" sequence from a real TUM-layout sequence (bench/real_table.sh
--there-and-back, --ping-pong); not part of the tests.

    there_and_back.py SEQUENCE_DIR OUT_DIR PHASE [--legs N] [--step S]

The chunk is played N times (legs, default 2), forwards and backwards in turn, using every
S-th associated pair (default 2). Leg k uses the pairs from (PHASE + k) mod S, so with the
default the outward leg is every 2nd pair from pair PHASE, forwards, and the return leg every
2nd pair from the other phase, backwards: it revisits the outward leg's views after the drift
of the whole outward leg, in different images (never the same frame twice). With S = 1
(--ping-pong) every leg plays every frame at the full rate: the return legs see the very
images of the legs before them, in reverse order (a return leg leaves out both end frames).
Timestamps are rewritten evenly (S original frame intervals apart, depth keeping its offset
from colour); the ground truth is rewritten to the new timestamps (the original pose nearest
in time, within 20 ms, as the TUM tools associate). Image paths point into the original;
detections.json is linked (detections follow image basenames).

Rolling shutter: a Kinect's rows are read top to bottom while the camera moves. Played
backwards, an image keeps the shear of its original motion, which the reversed motion model
would undo in the wrong direction, so camera.yaml sets Tracking.rollingShutterReadout: 0
(global shutter, as ORB-SLAM2) for every leg alike.
"""
import argparse
import bisect
import os
import sys


def read_rows(path, min_fields):
    with open(path) as f:
        rows = [line.split() for line in f if not line.startswith("#")]
    return [r for r in rows if len(r) >= min_fields]


def main():
    parser = argparse.ArgumentParser(description="Derive a there-and-back sequence (see the module's docstring).")
    parser.add_argument("sequence_dir")
    parser.add_argument("out_dir")
    parser.add_argument("phase", type=int, help="first pair of the outward leg, 0 <= PHASE < STEP")
    parser.add_argument("--legs", type=int, default=2, help="legs back and forth, >= 2 (default 2)")
    parser.add_argument("--step", type=int, default=2, help="every STEP-th pair, >= 1 (default 2)")
    a = parser.parse_args()
    legs, step = a.legs, a.step
    if legs < 2 or step < 1 or not 0 <= a.phase < step:
        parser.error("need --legs >= 2, --step >= 1 and 0 <= PHASE < STEP")
    seq, out, phase = os.path.realpath(a.sequence_dir), a.out_dir, a.phase
    for name in ("associations.txt", "groundtruth.txt", "camera.yaml"):
        if not os.path.isfile(os.path.join(seq, name)):
            sys.exit(f"there_and_back: {os.path.join(seq, name)} is missing")

    def absolute(p):
        return p if p.startswith("/") else os.path.join(seq, p)

    pairs = [(float(r[0]), absolute(r[1]), float(r[2]), absolute(r[3]))
             for r in read_rows(os.path.join(seq, "associations.txt"), 4)]
    if len(pairs) < 2 * step:
        sys.exit(f"there_and_back: {seq}/associations.txt has {len(pairs)} pairs, too few")
    played = []
    for k in range(legs):
        leg = pairs[(phase + k) % step::step]
        if k % 2 == 1:
            leg = leg[::-1]
        # With every frame, a return leg leaves out both ends: the frame it turns at (the last
        # of the leg before) and the first frame (the next leg's start). The legs make round
        # trips, each frame shown once per leg.
        played += leg[1:-1] if step == 1 and k % 2 == 1 else leg
    truth = sorted((float(r[0]), r[1:8]) for r in read_rows(os.path.join(seq, "groundtruth.txt"), 8))
    times = [t for t, _ in truth]

    def pose_at(t):
        k = bisect.bisect_left(times, t)
        near = min((j for j in (k - 1, k) if 0 <= j < len(times)), key=lambda j: abs(times[j] - t))
        return truth[near][1] if abs(times[near] - t) <= 0.02 else None

    interval = step * (pairs[-1][0] - pairs[0][0]) / (len(pairs) - 1)
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "associations.txt"), "w") as fa, open(os.path.join(out, "groundtruth.txt"), "w") as fg:
        fg.write("# timestamp tx ty tz qx qy qz qw (there and back of %s)\n" % seq)
        for k, (t, rgb, t_depth, depth) in enumerate(played):
            t_new = pairs[0][0] + k * interval
            fa.write("%.6f %s %.6f %s\n" % (t_new, rgb, t_new + (t_depth - t), depth))
            pose = pose_at(t)
            if pose is not None:
                fg.write("%.6f %s\n" % (t_new, " ".join(pose)))
    with open(os.path.join(seq, "camera.yaml")) as f:
        camera = [line for line in f if not line.startswith("Tracking.rollingShutterReadout:")]
    if camera and not camera[-1].endswith("\n"):
        camera[-1] += "\n"
    camera.append("Tracking.rollingShutterReadout: 0  # there and back: reversed images keep their shear\n")
    with open(os.path.join(out, "camera.yaml"), "w") as f:
        f.writelines(camera)
    detections = os.path.join(seq, "detections.json")
    link = os.path.join(out, "detections.json")
    if os.path.isfile(detections) and not os.path.lexists(link):
        os.symlink(detections, link)


if __name__ == "__main__":
    main()
