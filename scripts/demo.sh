#!/usr/bin/env bash
# Installs dependencies, builds voom, generates the synthetic sequence, runs the whole
# pipeline on it, exports every product and renders a snapshot. Prints where the
# outputs are.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
BUILD_DIR="${VOOM_BUILD_DIR:-build}"
OUT="${VOOM_DEMO_DIR:-$ROOT/out/demo}"

bash scripts/install-deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD_DIR" -j2 --target voom
VOOM="$ROOT/$BUILD_DIR/voom"

mkdir -p "$OUT"
echo "== voom synth (easy preset) -> $OUT/synth"
"$VOOM" synth --out "$OUT/synth" --preset easy
echo "== voom eval: ground truth against itself (ATE must be 0)"
"$VOOM" eval --groundtruth "$OUT/synth/groundtruth.txt" --estimate "$OUT/synth/groundtruth.txt" --no-rpe
echo "== voom run -> $OUT/run"
"$VOOM" run --sequence "$OUT/synth" --out "$OUT/run" --snapshot
echo "== voom eval: trajectory and objects against the ground truth"
"$VOOM" eval --groundtruth "$OUT/synth/groundtruth.txt" --estimate "$OUT/run/trajectory.txt" \
  --objects-gt "$OUT/synth/objects_gt.json" --objects "$OUT/run/objects.json" \
  --write-alignment "$OUT/run/gt_from_est.txt"
echo "== voom export -> $OUT/export"
"$VOOM" export --map "$OUT/run/map.voom" --out "$OUT/export"
echo "== voom compare: the TSDF mesh against the true surface -> $OUT/tsdf_distance.ply"
"$VOOM" compare "$OUT/synth/scene_gt_seen.ply" "$OUT/export/tsdf_mesh.ply" --transform "$OUT/run/gt_from_est.txt" \
  --colored "$OUT/tsdf_distance.ply" --max-accuracy 0.005
echo "== voom render -> $OUT/snapshot_top.png"
"$VOOM" render --map "$OUT/run/map.voom" --out "$OUT/snapshot_top.png" --view top \
  --groundtruth "$OUT/synth/groundtruth.txt"
echo
echo "demo outputs:"
echo "  synthetic sequence:       $OUT/synth"
echo "  trajectory, map, objects: $OUT/run (trajectory.txt keyframes.txt map.voom objects.json stats.json snapshot.png)"
echo "  exports:                  $OUT/export (sparse/dense .pcd/.ply, octomap.bt, octomap_color.ot, ellipsoids.ply/.obj, tsdf_mesh.ply)"
echo "  snapshot:                 $OUT/snapshot_top.png"
echo "  TSDF coloured by error:   $OUT/tsdf_distance.ply (voom render --map $OUT/run/map.voom --dense $OUT/tsdf_distance.ply)"
