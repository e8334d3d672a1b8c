#!/usr/bin/env bash
# Dense-map quality against ground truth (`voom compare`), the figures of the README.
#
#   bench/dense_quality.sh [--out DIR] [--presets easy,hard] [--no-real] [--no-speed] [--table-only] [--reuse]
#                          [SEQUENCE...]
#
# Synthetic (voom synth --preset P): voom run, then the dense cloud and the TSDF mesh of
#   (a) voom's keyframes at voom's poses, brought into the world frame by the ATE alignment
#       (voom eval --write-alignment),
#   (b) the same keyframes at the ground-truth poses (voom export --map --poses),
#   (c) every frame at the ground-truth poses (voom export --sequence --poses),
#   (d) every tracked frame of voom's map at voom's poses (voom export --map --frames all,
#       the poses of OUT/trajectory.txt; aligned as in (a)),
# each against scene_gt_seen.ply (the true surface the sequence sees at 0.3-4 m); (a) also
# against the whole scene_gt.ply.
# Real (every TUM sequence in $VOOM_DATA_DIR, default ../shared/data, and the folders given):
#   voom's dense cloud (aligned as in (a)) against the dense cloud of the same keyframes at
#   the motion-capture poses, and against the one of every frame at those poses.
#   ATE-aligned, and aligned by the first frame's poses then refined by ICP (--align).
# Speed: two clouds of one million points, `voom compare` three times, the median.
# --reuse keeps the real sequences' runs and exports found in DIR (only compares again).
# Writes DIR/table.md (and every compare report as DIR/json/*.json); prints the table.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
OUT="$ROOT/build/bench_dense_quality"
PRESETS="easy,hard"
REAL=1
SPEED=1
SEQUENCES=()
TABLE_ONLY=0
REUSE=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) OUT="$2"; shift 2 ;;
    --presets) PRESETS="$2"; shift 2 ;;
    --no-real) REAL=0; shift ;;
    --no-speed) SPEED=0; shift ;;
    --table-only) PRESETS=""; REAL=0; SPEED=0; TABLE_ONLY=1; shift ;;
    --reuse) REUSE=1; shift ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) SEQUENCES+=("$1"); shift ;;
  esac
done
[[ -x "$VOOM" ]] || { echo "dense_quality: $VOOM not built (cmake --build build -j2)" >&2; exit 1; }
DATA="${VOOM_DATA_DIR:-$ROOT/../shared/data}"
if [[ $REAL -eq 1 && $TABLE_ONLY -eq 0 && -d "$DATA" ]]; then
  for d in "$DATA"/tum_*; do [[ -f "$d/groundtruth.txt" ]] && SEQUENCES+=("$d"); done
fi
mkdir -p "$OUT/json"
TAU="0.01,0.02,0.05"

log() { echo "[dense_quality $(date +%H:%M:%S)] $*" >&2; }
# compare NAME REF TEST [voom compare args]
compare() {
  local name="$1" ref="$2" test="$3"; shift 3
  "$VOOM" compare "$ref" "$test" --tau "$TAU" --json "$@" >"$OUT/json/$name.json"
}
export_products() {  # DIR WHAT [voom export args]
  local dir="$1" what="$2"; shift 2
  [[ $REUSE -eq 1 && -f "$dir/dense.ply" ]] && return 0
  "$VOOM" export --out "$dir" --what "$what" --quiet "$@" >"$dir.log" 2>&1
}

# first_frame_alignment GT EST OUT: gt_from_est = gt(t) est(t)^-1 at the estimate's first
# timestamp (nearest ground-truth pose within 20 ms), as a 4x4 file for --transform.
first_frame_alignment() {
  /usr/bin/python3 - "$1" "$2" "$3" <<'PY'
import sys
import numpy as np
def pose(v):
    x, y, z, w = v[4:8]
    t = np.eye(4)
    t[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    t[:3, 3] = v[1:4]
    return t
def rows(path):
    return [list(map(float, l.split())) for l in open(path) if l.strip() and not l.startswith("#")]
gt, est = rows(sys.argv[1]), rows(sys.argv[2])
first = est[0]
nearest = min(gt, key=lambda v: abs(v[0] - first[0]))
assert abs(nearest[0] - first[0]) < 0.02, "no ground-truth pose near the first estimate"
m = pose(nearest) @ np.linalg.inv(pose(first))
m[3] = [0, 0, 0, 1]
np.savetxt(sys.argv[3], m, fmt="%.12g", header="gt_from_est from the first frame's poses")
PY
}

IFS=',' read -r -a preset_list <<<"$PRESETS"
for preset in "${preset_list[@]}"; do
  [[ -n "$preset" ]] || continue
  W="$OUT/synth_$preset"
  log "synth $preset"
  mkdir -p "$W"
  "$VOOM" synth --out "$W/seq" --preset "$preset" >"$W.synth.log" 2>&1
  log "run $preset"
  "$VOOM" run --sequence "$W/seq" --out "$W/run" >"$W.run.log" 2>&1
  "$VOOM" eval --groundtruth "$W/seq/groundtruth.txt" --estimate "$W/run/trajectory.txt" --no-rpe --json \
    --write-alignment "$W/gt_from_est.txt" >"$OUT/json/synth_${preset}_eval.json"
  step=1
  [[ "$preset" == "hard" ]] && step=3  # 900 frames: every third (300) for the every-frame reference
  log "export $preset"
  export_products "$W/voom" dense,tsdf --map "$W/run/map.voom"
  export_products "$W/kf_gt" dense,tsdf --map "$W/run/map.voom" --poses "$W/seq/groundtruth.txt"
  export_products "$W/all_gt" dense,tsdf --sequence "$W/seq" --poses "$W/seq/groundtruth.txt" --frame-step $step
  export_products "$W/all_voom" dense,tsdf --map "$W/run/map.voom" --frames all --frame-step $step
  log "compare $preset"
  for product in dense.ply tsdf_mesh.ply; do
    p="${product%%.*}"
    compare "synth_${preset}__voom__${p}" "$W/seq/scene_gt_seen.ply" "$W/voom/$product" --transform "$W/gt_from_est.txt"
    compare "synth_${preset}__voom_full__${p}" "$W/seq/scene_gt.ply" "$W/voom/$product" --transform "$W/gt_from_est.txt"
    compare "synth_${preset}__kf_gt__${p}" "$W/seq/scene_gt_seen.ply" "$W/kf_gt/$product"
    compare "synth_${preset}__all_gt__${p}" "$W/seq/scene_gt_seen.ply" "$W/all_gt/$product"
    compare "synth_${preset}__all_voom__${p}" "$W/seq/scene_gt_seen.ply" "$W/all_voom/$product" \
      --transform "$W/gt_from_est.txt"
  done
done

for seq in "${SEQUENCES[@]}"; do
  name="$(basename "$seq")"
  W="$OUT/real_$name"
  mkdir -p "$W"
  log "run $name"
  [[ $REUSE -eq 1 && -f "$W/run/map.voom" ]] || "$VOOM" run --sequence "$seq" --out "$W/run" >"$W.run.log" 2>&1
  "$VOOM" eval --groundtruth "$seq/groundtruth.txt" --estimate "$W/run/trajectory.txt" --no-rpe --json \
    --write-alignment "$W/gt_from_est.txt" >"$OUT/json/real_${name}_eval.json"
  log "export $name"
  export_products "$W/voom" dense --map "$W/run/map.voom" --sequence "$seq"
  export_products "$W/kf_gt" dense --map "$W/run/map.voom" --sequence "$seq" --poses "$seq/groundtruth.txt"
  export_products "$W/all_gt" dense --sequence "$seq" --poses "$seq/groundtruth.txt"
  export_products "$W/all_voom" dense --map "$W/run/map.voom" --sequence "$seq" --frames all
  log "compare $name"
  # fr1_rpy turns in place: the ATE alignment (positions only) leaves the rotation poorly
  # determined (16 degrees off on 0_150). The clouds are also compared from the first-frame
  # alignment gt_from_est = gt(t0) est(t0)^-1 (voom's map frame is its first camera),
  # refined by ICP: the shape error of the dense map.
  first_frame_alignment "$seq/groundtruth.txt" "$W/run/trajectory.txt" "$W/gt_from_first.txt"
  compare "real_${name}__voom_vs_kf_gt__dense" "$W/kf_gt/dense.ply" "$W/voom/dense.ply" --transform "$W/gt_from_est.txt"
  for pair in "voom_vs_kf_gt voom kf_gt" "voom_vs_all_gt voom all_gt" "all_voom_vs_all_gt all_voom all_gt"; do
    read -r case test ref <<<"$pair"
    compare "real_${name}__${case}_icp__dense" "$W/$ref/dense.ply" "$W/$test/dense.ply" --transform "$W/gt_from_first.txt" \
      --align --icp-voxel 0.02
  done
done

if [[ $SPEED -eq 1 ]]; then
  log "speed: two clouds of 1M points"
  /usr/bin/python3 - "$OUT" <<'PY'
import sys
import numpy as np
out = sys.argv[1]
rng = np.random.default_rng(1)
for name, shift in (("speed_a", 0.0), ("speed_b", 0.003)):
    # A wavy 3 m x 3 m surface, the second copy 3 mm above the first.
    p = rng.uniform(0, 3, (1_000_000, 3)).astype(np.float32)
    p[:, 2] = np.sin(p[:, 0]) * np.cos(p[:, 1]) + shift
    with open(f"{out}/{name}.ply", "wb") as f:
        f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000\n"
                b"property float x\nproperty float y\nproperty float z\nend_header\n")
        f.write(p.tobytes())
PY
  for i in 1 2 3; do compare "speed_$i" "$OUT/speed_a.ply" "$OUT/speed_b.ply"; done
fi

/usr/bin/python3 - "$OUT" <<'PY'
import glob, json, os, sys
out = sys.argv[1]
rows = []
def load(name):
    path = os.path.join(out, "json", name + ".json")
    return json.load(open(path)) if os.path.exists(path) else None
def fmt_row(label, j):
    f = {round(x["tau"], 3): x["fscore"] for x in j["fscores"]}
    a, c = j["accuracy"], j["completeness"]
    return (f"| {label} | {a['median']*1000:.2f} | {a['p90']*1000:.2f} | {c['median']*1000:.2f} | "
            f"{c['p90']*1000:.1f} | {f.get(0.01, 0):.3f} | {f.get(0.02, 0):.3f} | {f.get(0.05, 0):.3f} |")
header = ("| case | accuracy median mm | accuracy p90 mm | completeness median mm | completeness p90 mm | "
          "F @ 1 cm | F @ 2 cm | F @ 5 cm |\n|---|---|---|---|---|---|---|---|")
lines = ["## Synthetic scenes against scene_gt_seen.ply (full: against scene_gt.ply)", "", header]
labels = {"voom": "voom keyframes, voom poses (ATE-aligned)", "voom_full": "same, against the whole scene_gt.ply",
          "kf_gt": "voom keyframes, ground-truth poses", "all_voom": "every tracked frame, voom poses (--frames all, ATE-aligned)",
          "all_gt": "every frame, ground-truth poses"}
for preset in ("easy", "hard"):
    ev = load(f"synth_{preset}_eval")
    for product in ("dense", "tsdf_mesh"):
        for case in ("voom", "voom_full", "kf_gt", "all_voom", "all_gt"):
            j = load(f"synth_{preset}__{case}__{product}")
            if j:
                lines.append(fmt_row(f"{preset}, {product}: {labels[case]}", j))
    if ev:
        lines.append(f"| {preset}: ATE RMSE {ev['ate']['rmse']*1000:.2f} mm | | | | | | | |")
lines += ["", "## Real sequences: dense clouds at voom's poses (ATE-aligned) against dense clouds at the mocap poses", "", header]
for path in sorted(glob.glob(os.path.join(out, "json", "real_*__voom_vs_kf_gt__dense.json"))):
    name = os.path.basename(path).split("__")[0][len("real_"):]
    ev = load(f"real_{name}_eval")
    for case, label in (("voom_vs_kf_gt", "voom keyframes vs the same keyframes at the mocap poses, ATE alignment"),
                        ("voom_vs_kf_gt_icp", "the same, first-frame alignment + ICP"),
                        ("voom_vs_all_gt_icp", "voom keyframes vs every frame at the mocap poses, first frame + ICP"),
                        ("all_voom_vs_all_gt_icp", "every frame at voom's poses vs every frame at the mocap poses, first frame + ICP")):
        j = load(f"real_{name}__{case}__dense")
        if j:
            lines.append(fmt_row(f"{name} vs {label}", j))
    if ev:
        lines.append(f"| {name}: ATE RMSE {ev['ate']['rmse']*1000:.1f} mm | | | | | | | |")
speed = [load(f"speed_{i}") for i in (1, 2, 3)]
speed = [s for s in speed if s]
if speed:
    t = sorted(s["seconds"] for s in speed)
    lines += ["", f"voom compare, 1M vs 1M points: {t[len(t)//2]:.2f} s median of {len(t)} "
              f"(min {t[0]:.2f}, max {t[-1]:.2f}; distances {sorted(s['seconds_distances'] for s in speed)[len(t)//2]:.2f} s)"]
text = "\n".join(lines) + "\n"
open(os.path.join(out, "table.md"), "w").write(text)
print(text)
PY
