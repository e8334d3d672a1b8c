#!/usr/bin/env bash
# One job of bench/real_table.sh: one `voom run` of one sequence under one mode and one
# perturbation, evaluated against the sequence's ground truth. Self-contained so that the
# same job line runs under GNU parallel on this machine, on other machines (--sshlogin,
# with the repository and data at the same paths) or as one task of a Slurm array.
#
#   bench/real_job.sh VOOM SEQUENCE_DIR RESULT_DIR SEQUENCE_NAME MODE PERTURBATION [voom run args...]
#
# Writes RESULT_DIR/result.json (the figures of this run) and keeps the run's outputs
# and log beside it. PERTURBATION is a label ("nFeatures=950"); the run arguments that
# realise it come after it, with the mode's own arguments.
set -uo pipefail
VOOM="$1"; SEQ="$2"; DIR="$3"; NAME="$4"; MODE="$5"; PERT="$6"
shift 6
mkdir -p "$DIR"
status=0
/usr/bin/time -f "%e %U %M" -o "$DIR/time.txt" "$VOOM" run --sequence "$SEQ" --out "$DIR/run" "$@" \
  >"$DIR/log.txt" 2>&1 || status=$?
if [[ $status -eq 0 ]]; then
  "$VOOM" eval --groundtruth "$SEQ/groundtruth.txt" --estimate "$DIR/run/trajectory.txt" --no-rpe --json \
    >"$DIR/eval.json" 2>>"$DIR/log.txt" || status=$?
fi
python3 - "$DIR" "$NAME" "$MODE" "$PERT" "$status" "$*" "$SEQ" <<'PY'
import json, os, sys
d, name, mode, pert, status, args = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5]), sys.argv[6]
seq = os.path.realpath(sys.argv[7])
r = {"sequence": name, "mode": mode, "perturbation": pert, "args": args, "status": status, "sequence_dir": seq}
if status == 0:
    stats = json.load(open(os.path.join(d, "run", "stats.json")))
    ev = json.load(open(os.path.join(d, "eval.json")))
    wall, user, rss_kb = open(os.path.join(d, "time.txt")).read().split()[-3:]
    frame = stats["timing_ms"].get("frame", {})
    r.update({
        "ate_rmse": ev["ate"]["rmse"], "frames": stats["frames"], "lost": stats["lost_frames"],
        "keyframes": stats["keyframes"], "map_points": stats["map_points"], "objects": stats.get("objects", 0),
        "tracking_median_ms": frame.get("median_ms", 0.0), "tracking_p90_ms": frame.get("p90_ms", 0.0),
        "wall_s": float(wall), "user_s": float(user), "peak_rss_mb": int(rss_kb) / 1024.0,
        "real_time_factor": stats["sequence_duration_s"] / max(float(wall), 1e-9),
    })
    for key in ("guided", "local_map", "local_ba"):
        if key in stats: r[key] = stats[key]
json.dump(r, open(os.path.join(d, "result.json"), "w"), indent=1)
PY
exit $status
