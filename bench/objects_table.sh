#!/usr/bin/env bash
# Object-map comparison in the form of the VOOM paper's Table III (not part of the tests):
# objects found by each data association (DA1..DA4) and observation model (M1, M2)
# against the ground truth of a synthetic sequence with class flips and misses.
#
#   bench/objects_table.sh [SEQUENCE_DIR]   (default: generates `voom synth --preset hard`
#                                            with class flips 0.2, misses 0.15)
#   FLIP_RUN=N: the generated sequence's wrong categories persist N frames per object
#   (a detector's lasting confusion); default 1, independent per detection.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
OUT="${BENCH_OUT:-$(mktemp -d /tmp/voom_objects.XXXXXX)}"
SEQ="${1:-}"
[[ -x "$VOOM" ]] || { echo "bench: $VOOM not built"; exit 1; }
if [[ -z "$SEQ" ]]; then
  SEQ="$OUT/synth_hard"
  "$VOOM" synth --out "$SEQ" --preset hard --class-flip 0.2 --class-flip-run "${FLIP_RUN:-1}" --miss-rate 0.15 \
    >/dev/null 2>&1
fi
for da in da1 da2 da3 da4; do
  for m in m1 m2; do
    run="$OUT/${da}_${m}"
    "$VOOM" run --sequence "$SEQ" --out "$run" --sequential --association "$da" --observation "$m" >"$run.log" 2>&1 ||
      { echo "bench: $da/$m failed, see $run.log"; exit 1; }
    "$VOOM" eval --groundtruth "$SEQ/groundtruth.txt" --estimate "$run/trajectory.txt" --no-rpe \
      --objects-gt "$SEQ/objects_gt.json" --objects "$run/objects.json" --json >"$run/eval.json"
  done
done
python3 - "$OUT" "$SEQ" <<'PY'
import json, os, sys
out, seq = sys.argv[1], sys.argv[2]
print(f"voom objects table: {seq} (outputs in {out})")
print("| association | observation | objects (gt) | matched | same class | mean centre error m | mean 3D IoU | ATE m |")
print("|---|---|---|---|---|---|---|---|")
for da in ["da1", "da2", "da3", "da4"]:
    for m in ["m1", "m2"]:
        e = json.load(open(os.path.join(out, f"{da}_{m}", "eval.json")))
        o = e["objects"]
        err = o.get("mean_center_error"); iou = o.get("mean_iou")
        print(f"| {da.upper()} | {m.upper()} | {o['est_count']} ({o['gt_count']}) | {o['matched']} | {o.get('same_category_matches', '-')} | "
              f"{err if err is None else round(err, 3)} | {iou if iou is None else round(iou, 3)} | {e['ate']['rmse']:.4f} |")
PY
