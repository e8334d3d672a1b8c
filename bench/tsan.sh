#!/usr/bin/env bash
# bench/tsan.sh — ThreadSanitizer check of voom's threaded modes on the real chunk.
#
# Builds `voom` with -DVOOM_SANITIZE=thread in build-tsan/ (voom's own code instrumented;
# OpenCV, Ceres and the other libraries are not) and runs
#   voom run --sequence SEQ                      (default: prefetch thread + lockstep mapping thread)
#   voom run --sequence SEQ --free-mapping       (mapping thread running freely beside tracking)
# each with the sequence's detections and with --detections none. Any TSan report fails
# the script (halt_on_error, reports kept in build-tsan/tsan-reports/). The suppressions in
# .ci/tsan.supp cover the uninstrumented libraries' own threads only (see the file).
# Env: VOOM_DATA_DIR (default ../shared/data), TSAN_SEQUENCE (default tum_fr1_rpy_0_150),
# VOOM_JOBS (default 2). Not part of CI (see README, "Sanitizers", for the time it takes).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${VOOM_TSAN_BUILD_DIR:-$root/build-tsan}"
data="${VOOM_DATA_DIR:-$root/../shared/data}"
seq="$data/${TSAN_SEQUENCE:-tum_fr1_rpy_0_150}"
jobs="${VOOM_JOBS:-2}"
[ -d "$seq" ] || { echo "tsan.sh: $seq not found (set VOOM_DATA_DIR)" >&2; exit 1; }

cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOOM_SANITIZE=thread \
  -DVOOM_BUILD_TESTS=OFF -DVOOM_PYTHON=OFF >/dev/null
cmake --build "$build" -j"$jobs" --target voom

reports="$build/tsan-reports"
rm -rf "$reports" && mkdir -p "$reports"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:history_size=4:suppressions=$root/.ci/tsan.supp:log_path=$reports/tsan"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

status=0
run() {
  local name="$1"; shift
  local t0; t0=$(date +%s)
  if "$build/voom" run --sequence "$seq" --out "$out/$name" "$@" >"$out/$name.log" 2>&1; then
    echo "tsan.sh: $name: ok ($(( $(date +%s) - t0 )) s)"
  else
    echo "tsan.sh: $name: FAILED (exit $?)"; cat "$out/$name.log"; status=1
  fi
}
run threaded
run threaded-nodet --detections none
run free-mapping --free-mapping
run free-mapping-nodet --free-mapping --detections none

if [ -n "$(find "$reports" -type f)" ]; then
  for f in "$reports"/*; do echo "=== $f"; cat "$f"; done
  status=1
fi
[ "$status" -eq 0 ] && echo "tsan.sh: no ThreadSanitizer report" || echo "tsan.sh: FAILED"
exit "$status"
