#!/usr/bin/env bash
# Accuracy / speed / memory benchmark of `voom run` (not part of the test suite).
#
#   bench/run_bench.sh SEQUENCE_DIR [RUNS=3] [-- extra voom run arguments]
#
# Runs `voom run` RUNS times on the sequence (threads on, as users run it), evaluates
# each run against SEQUENCE_DIR/groundtruth.txt with `voom eval --json`, and prints one
# table: ATE RMSE (all frames, keyframes), lost frames, keyframes, median / p90
# tracking ms per frame (extraction included), local mapping ms per keyframe, real-time
# factor (sequence duration / wall time, start-up included) and peak RSS; the last
# row is the median over the runs.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
SEQ="${1:?usage: bench/run_bench.sh SEQUENCE_DIR [RUNS] [-- voom run args]}"
shift
RUNS=3
if [[ $# -gt 0 && "$1" != "--" ]]; then RUNS="$1"; shift; fi
if [[ $# -gt 0 && "$1" == "--" ]]; then shift; fi
EXTRA=("$@")
OUT="${BENCH_OUT:-$(mktemp -d /tmp/voom_bench.XXXXXX)}"
[[ -x "$VOOM" ]] || { echo "bench: $VOOM not built (cmake --build build)"; exit 1; }
[[ -f "$SEQ/groundtruth.txt" ]] || { echo "bench: $SEQ/groundtruth.txt not found"; exit 1; }

for i in $(seq 1 "$RUNS"); do
  run="$OUT/run_$i"
  mkdir -p "$run"
  /usr/bin/time -f "%e %M" -o "$run/time.txt" "$VOOM" run --sequence "$SEQ" --out "$run" "${EXTRA[@]}" \
    >"$run/log.txt" 2>&1 || { echo "bench: run $i failed, see $run/log.txt"; tail -5 "$run/log.txt"; exit 1; }
  "$VOOM" eval --groundtruth "$SEQ/groundtruth.txt" --estimate "$run/trajectory.txt" --json >"$run/eval.json"
  "$VOOM" eval --groundtruth "$SEQ/groundtruth.txt" --estimate "$run/keyframes.txt" --json >"$run/eval_kf.json"
done

python3 - "$OUT" "$RUNS" "$SEQ" <<'PY'
import json, statistics, sys, os
out, runs, seq = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rows = []
for i in range(1, runs + 1):
    d = os.path.join(out, f"run_{i}")
    stats = json.load(open(os.path.join(d, "stats.json")))
    ev = json.load(open(os.path.join(d, "eval.json")))
    evk = json.load(open(os.path.join(d, "eval_kf.json")))
    wall, rss_kb = open(os.path.join(d, "time.txt")).read().split()[-2:]
    t = stats["timing_ms"]
    frame = t.get("frame", {})
    lm = t.get("local_mapping", {})
    rows.append({
        "ate": ev["ate"]["rmse"], "ate_kf": evk["ate"]["rmse"],
        "lost": stats["lost_frames"], "kf": stats["keyframes"],
        "trk_med": frame.get("median_ms", 0), "trk_p90": frame.get("p90_ms", 0),
        "lm_med": lm.get("median_ms", 0),
        "rtf": stats["sequence_duration_s"] / float(wall), "rss": int(rss_kb) / 1024.0,
        "objects": stats.get("objects", 0),
    })
cols = [("ATE m", "ate", "%.4f"), ("ATE KF m", "ate_kf", "%.4f"), ("lost", "lost", "%d"), ("KFs", "kf", "%d"),
        ("trk med ms", "trk_med", "%.1f"), ("trk p90 ms", "trk_p90", "%.1f"), ("LM ms/KF", "lm_med", "%.1f"),
        ("RT factor", "rtf", "%.2f"), ("peak RSS MB", "rss", "%.0f"), ("objects", "objects", "%d")]
print(f"voom bench: {seq}, {runs} runs (outputs in {out})")
print("| run | " + " | ".join(c[0] for c in cols) + " |")
print("|---" * (len(cols) + 1) + "|")
for i, r in enumerate(rows, 1):
    print(f"| {i} | " + " | ".join(c[2] % r[c[1]] for c in cols) + " |")
med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
print("| median | " + " | ".join(c[2] % med[c[1]] for c in cols) + " |")
PY
