#!/usr/bin/env bash
# Installs dependencies, builds voom, generates the synthetic sequence and runs the
# pipeline on it. Prints where the outputs are.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
BUILD_DIR="${VOOM_BUILD_DIR:-build}"
OUT="${VOOM_DEMO_DIR:-$ROOT/out/demo}"

bash scripts/install-deps.sh
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD_DIR" -j2
VOOM="$ROOT/$BUILD_DIR/voom"

mkdir -p "$OUT"
echo "== voom synth (easy preset) -> $OUT/synth"
"$VOOM" synth --out "$OUT/synth" --preset easy
echo "== voom eval: ground truth against itself (ATE must be 0)"
"$VOOM" eval --groundtruth "$OUT/synth/groundtruth.txt" --estimate "$OUT/synth/groundtruth.txt"
echo
echo "demo outputs:"
echo "  synthetic sequence: $OUT/synth"
