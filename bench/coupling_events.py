#!/usr/bin/env python3
"""Check the object coupling's moves of one run against the ground truth; not part of the tests.

    SPDLOG_LEVEL=debug voom run --sequence SEQ --out OUT ... > LOG 2>&1
    coupling_events.py SEQ LOG [--align-frames N] [--threshold M] [--voom PATH]

The coupling moves a run in two ways (README, "The VOOM ablation"): tracking snaps a frame onto
the pose the associated objects' old points agree on, and mapping's object-guided fusion
corrects the drift of the recent map. Either can be wrong: the old points may be a copy of the
place that is itself off. This script reads, from the debug log, each frame's pose as tracking
gave it at the time (its camera centre) and every snap and drift correction, aligns the tracked
centres of frames 0..N-1 to the ground truth (`voom eval --write-alignment`, the TUM tools'
Horn alignment; by default N = 150, before any revisit), and prints each move with the frame's
error before and after it:
  - a snap at frame f: the error of frame f-1, against the mean of frames f and f+1;
  - a drift correction at keyframe k, made from frame f: the error of frame f (tracked before the
    correction) against the mean of frames f+1 and f+2 (tracked on the corrected map).
A move "helped" when the error fell by more than the threshold (default 0.01 m) and "hurt" when
it rose by more; the counts close the report. Frame numbers are the order of associations.txt.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

TRACKED = re.compile(r"\] frame (\d+): initial \d+ matches, .* at (-?[0-9.]+) (-?[0-9.]+) (-?[0-9.]+)$")
NEW_KEYFRAME = re.compile(r"\] frame (\d+): new keyframe (\d+) ")
SNAP = re.compile(r"\] frame (\d+): (?:pose taken from the objects' points|snapped onto the old map) \(([0-9.]+) mm")
CORRECTION = re.compile(r"\] keyframe (\d+): drift ([0-9.]+) mm, ([0-9.]+) deg corrected on the (\d+) keyframes "
                        r"after keyframe (\d+)")


def read_rows(path):
    with open(path) as f:
        return [line.split() for line in f if line.strip() and not line.startswith("#")]


def alignment(voom, truth_path, frames):
    """gt_from_est (3x4 rows) of the tracked centres of `frames`, by voom eval."""
    with tempfile.TemporaryDirectory() as tmp:
        est, out = os.path.join(tmp, "tracked.txt"), os.path.join(tmp, "gt_from_est.txt")
        with open(est, "w") as f:
            for t, c in frames:
                f.write("%.6f %.6f %.6f %.6f 0 0 0 1\n" % (t, *c))
        p = subprocess.run([voom, "eval", "--groundtruth", truth_path, "--estimate", est, "--no-rpe",
                            "--write-alignment", out], capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit("coupling_events: voom eval failed: " + (p.stderr or p.stdout).strip())
        numbers = [float(w) for line in read_rows(out) for w in line]
    return [numbers[0:4], numbers[4:8], numbers[8:12]]


def main():
    parser = argparse.ArgumentParser(description="Check a run's snaps and drift corrections against the ground truth "
                                     "(see the module's docstring).")
    parser.add_argument("sequence_dir")
    parser.add_argument("log", help="the output of SPDLOG_LEVEL=debug voom run ...")
    parser.add_argument("--align-frames", type=int, default=150, help="frames aligned to the ground truth (default 150)")
    parser.add_argument("--threshold", type=float, default=0.01, help="m; a smaller change is neither (default 0.01)")
    root = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
    parser.add_argument("--voom", default=os.environ.get("VOOM", os.path.join(root, "build", "voom")))
    a = parser.parse_args()
    for name in ("associations.txt", "groundtruth.txt"):
        if not os.path.isfile(os.path.join(a.sequence_dir, name)):
            sys.exit(f"coupling_events: {os.path.join(a.sequence_dir, name)} is missing")
    if not os.path.isfile(a.log):
        sys.exit(f"coupling_events: {a.log} is missing")
    stamps = [float(r[0]) for r in read_rows(os.path.join(a.sequence_dir, "associations.txt"))]
    truth = sorted((float(r[0]), [float(x) for x in r[1:4]])
                   for r in read_rows(os.path.join(a.sequence_dir, "groundtruth.txt")) if len(r) >= 8)

    tracked, keyframe_frame, events = {}, {}, []
    with open(a.log) as f:
        for line in f:
            line = line.rstrip("\n")
            if m := TRACKED.search(line):
                tracked[int(m.group(1))] = [float(m.group(k)) for k in (2, 3, 4)]
            elif m := NEW_KEYFRAME.search(line):
                keyframe_frame[int(m.group(2))] = int(m.group(1))
            elif m := SNAP.search(line):
                events.append(("snap", int(m.group(1)), float(m.group(2)), ""))
            elif m := CORRECTION.search(line):
                k = int(m.group(1))
                events.append(("correction", keyframe_frame.get(k, -1), float(m.group(2)),
                               f"keyframe {k}, {m.group(3)} deg, {m.group(4)} keyframes after keyframe {m.group(5)}"))
    if not tracked:
        sys.exit(f"coupling_events: {a.log} has no tracked frames: was it run with SPDLOG_LEVEL=debug?")

    def true_position(frame):
        if frame >= len(stamps):
            return None
        t = stamps[frame]
        near = min(truth, key=lambda row: abs(row[0] - t))  # the TUM tools' nearest stamp, within 20 ms
        return near[1] if abs(near[0] - t) <= 0.02 else None

    first = [(stamps[i], tracked[i]) for i in sorted(tracked) if i < a.align_frames and true_position(i) is not None]
    if len(first) < 3:
        sys.exit(f"coupling_events: fewer than 3 tracked frames among the first {a.align_frames} have ground truth")
    T = alignment(a.voom, os.path.join(a.sequence_dir, "groundtruth.txt"), first)

    def error(frame):
        c, g = tracked.get(frame), true_position(frame)
        if c is None or g is None:
            return None
        p = [sum(T[r][k] * c[k] for k in range(3)) + T[r][3] for r in range(3)]
        return sum((p[k] - g[k]) ** 2 for k in range(3)) ** 0.5

    def mean(frames):
        e = [error(f) for f in frames]
        e = [x for x in e if x is not None]
        return sum(e) / len(e) if e else None

    counts = {}
    print(f"{len(tracked)} tracked frames, aligned on {len(first)}; error before -> after each move (m):")
    for kind, frame, size_mm, detail in events:
        before, after = (error(frame - 1), mean([frame, frame + 1])) if kind == "snap" else \
                        (error(frame), mean([frame + 1, frame + 2]))
        if before is None or after is None:
            verdict = "unknown"
        else:
            verdict = "helped" if after < before - a.threshold else "hurt" if after > before + a.threshold else "neither"
        counts[(kind, verdict)] = counts.get((kind, verdict), 0) + 1
        fmt = lambda x: "-" if x is None else "%.3f" % x
        print(f"  {kind:10s} frame {frame:5d} {size_mm:7.1f} mm  {fmt(before)} -> {fmt(after)}  {verdict:7s} {detail}")
    for kind in ("snap", "correction"):
        n = {v: counts.get((kind, v), 0) for v in ("helped", "hurt", "neither", "unknown")}
        print(f"{kind}s: {sum(n.values())}, helped {n['helped']}, hurt {n['hurt']}, neither {n['neither']}"
              + (f", unknown {n['unknown']}" if n["unknown"] else ""))


if __name__ == "__main__":
    main()
