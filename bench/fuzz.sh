#!/usr/bin/env bash
# bench/fuzz.sh [SECONDS] — libFuzzer runs of voom's input readers.
#
# Configures a clang++ build with -DVOOM_FUZZ=ON in build-fuzz/ (its own folder; the
# normal build and CI are unchanged), builds the targets in fuzz/ (ASan + UBSan +
# libFuzzer on voom's own code; OpenCV, nlohmann-json and the other libraries are not
# instrumented), seeds a corpus per target in a temporary folder from the shared data
# ($VOOM_DATA_DIR, else ../shared/data) plus the repository's configs and goldens, and
# runs each target SECONDS seconds (default 60):
#   fuzz_detections   detection JSON (DetectionFile::Read)
#   fuzz_camera_yaml  camera / system YAML (SystemConfig::Load)
#   fuzz_tum_lists    rgb.txt / depth.txt lists, trajectories, associations, rgb+depth association
#   fuzz_map_file     map.voom (header, bounded payload, contents; checksum fixed up)
#   fuzz_ply          voom's PLY reader (render --dense)
# Findings (crash-*, leak-*, timeout-*, oom-*) are kept in build-fuzz/artifacts/; turn
# each into a fixed bug and a regression test with the input in tests/<module>/fuzz_regressions/.
# Needs clang++ and its libFuzzer runtime (Debian: clang-14, libclang-rt-14-dev); not
# part of CI. Env: FUZZ_TARGETS="fuzz_map_file ..." to run a subset, FUZZ_JOBS (default 2)
# for the build.
set -euo pipefail

seconds="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-fuzz"
data="${VOOM_DATA_DIR:-$root/../shared/data}"
targets="${FUZZ_TARGETS:-fuzz_detections fuzz_camera_yaml fuzz_tum_lists fuzz_map_file fuzz_ply}"
cxx="${CXX_FUZZ:-$(command -v clang++ || command -v clang++-14 || true)}"
[ -n "$cxx" ] || { echo "fuzz.sh: clang++ not found (apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 1; }

cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DVOOM_FUZZ=ON -DVOOM_BUILD_TESTS=OFF >/dev/null
cmake --build "$build" -j"${FUZZ_JOBS:-2}" --target $targets >/dev/null

work="$(mktemp -d "${TMPDIR:-/tmp}/voom_fuzz.XXXXXX")"
trap 'rm -rf "$work"' EXIT
mkdir -p "$build/artifacts"

# Seeds: small copies only (the fuzzer mutates short inputs fastest).
seed() { mkdir -p "$work/$1"; }
seed fuzz_detections; seed fuzz_camera_yaml; seed fuzz_tum_lists; seed fuzz_map_file; seed fuzz_ply
for yaml in "$root"/config/*.yaml "$data"/*/camera.yaml; do
  [ -f "$yaml" ] && cp "$yaml" "$work/fuzz_camera_yaml/$(echo "$yaml" | md5sum | cut -c1-12).yaml"
done
n=0
for json in "$data"/*/detections.json "$data"/voom_format/*.json; do
  [ -f "$json" ] || continue
  n=$((n + 1))
  # The first few frames, still valid JSON.
  /usr/bin/python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); d=d[:3] if isinstance(d,list) else d; json.dump(d,open(sys.argv[2],"w"))' \
    "$json" "$work/fuzz_detections/seed$n.json" || head -c 4096 "$json" >"$work/fuzz_detections/seed$n.json"
done
# fuzz_tum_lists: first byte = reader (0 list, 1 trajectory, 2 associations, 3 rgb NUL depth).
n=0
for dir in "$data"/*/; do
  n=$((n + 1))
  [ -f "$dir/rgb.txt" ] && { printf '\0'; head -n 20 "$dir/rgb.txt"; } >"$work/fuzz_tum_lists/list$n"
  [ -f "$dir/groundtruth.txt" ] && { printf '\1'; head -n 20 "$dir/groundtruth.txt"; } >"$work/fuzz_tum_lists/traj$n"
  [ -f "$dir/associations.txt" ] && { printf '\2'; head -n 20 "$dir/associations.txt"; } >"$work/fuzz_tum_lists/assoc$n"
  [ -f "$dir/rgb.txt" ] && [ -f "$dir/depth.txt" ] &&
    { printf '\3'; head -n 20 "$dir/rgb.txt"; printf '\0'; head -n 20 "$dir/depth.txt"; } >"$work/fuzz_tum_lists/pair$n"
done
for traj in "$data"/eval_fixtures/*.txt; do
  [ -f "$traj" ] && { printf '\1'; head -n 20 "$traj"; } >"$work/fuzz_tum_lists/fixture_$(basename "$traj")"
done
VOOM_FUZZ_WRITE_SEEDS="$work/fuzz_map_file" "$build/fuzz_map_file"
for ply in "$root"/tests/golden/export/*.ply; do
  head -c 65536 "$ply" >"$work/fuzz_ply/$(basename "$ply")"
done
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n' \
  >"$work/fuzz_ply/triangle.ply"

# Inputs earlier runs found (kept as regression tests) seed the matching target too.
cp "$root"/tests/map/fuzz_regressions/* "$work/fuzz_map_file/" 2>/dev/null || true
cp "$root"/tests/viewer/fuzz_regressions/* "$work/fuzz_ply/" 2>/dev/null || true

status=0
for target in $targets; do
  dict=()
  [ -f "$root/fuzz/$target.dict" ] && dict=(-dict="$root/fuzz/$target.dict")
  echo "fuzz.sh: $target for ${seconds} s ($(ls "$work/$target" | wc -l) seeds)"
  # -rss_limit_mb: a reader must not need more than this for a 64 KB input.
  # TMPDIR: the targets write their input files under it, so they go with $work.
  if ! (cd "$work" && TMPDIR="$work" "$build/$target" "$work/$target" -max_total_time="$seconds" -max_len=65536 -timeout=10 \
      -rss_limit_mb=1024 -artifact_prefix="$build/artifacts/$target-" -print_final_stats=1 "${dict[@]}" \
      >"$work/$target.log" 2>&1); then
    status=1
    echo "fuzz.sh: $target FOUND A PROBLEM (artifacts in $build/artifacts/):"
    grep -E "ERROR|SUMMARY|runtime error|uncaught|Test unit written" "$work/$target.log" | head -20
  fi
  grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$work/$target.log" | tr '\n' ' '
  echo
done
exit $status
