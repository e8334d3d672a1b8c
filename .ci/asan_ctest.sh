#!/usr/bin/env bash
# Usage: asan_ctest.sh BUILD_DIR REPORT_DIR JOBS [ctest args...]
# Runs ctest in BUILD_DIR (sanitizer build, reports written under REPORT_DIR) and fails on a
# failed test or on any sanitizer report, even one from a child process whose exit status no
# test checks.
#
# One exception, handled narrowly: LeakSanitizer's tracer now and then crashes at a process's
# exit before checking anything (.ci/lsan_tracer_crash.sh says how that is recognised and
# why it is the runtime's fault). Such reports are set aside in REPORT_DIR.tracer-crashes;
# if nothing else was reported and no more tests failed than there were crashes, the failed
# tests run once more and that rerun decides. Any other report, more failures than crashes,
# or a crash again in the rerun fails as before.
set -uo pipefail
build_dir="$1"; logs="$2"; jobs="$3"; shift 3
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
crash_dir="${logs%/}.tracer-crashes"
rm -rf "$crash_dir"

# Moves the tracer-crash reports out of $logs (naming each on stderr); prints their count.
set_aside_tracer_crashes() {
  local crashes=0 f
  while IFS= read -r f; do
    [ -n "$f" ] || continue
    if bash "$here/lsan_tracer_crash.sh" "$f"; then
      mkdir -p "$crash_dir"
      echo "ci: LeakSanitizer's tracer crashed (a runtime fault, no leak check done), set aside: $f: $(head -n 1 "$f")" >&2
      mv "$f" "$crash_dir/$(basename "$f").$(date +%s%N)"
      crashes=$((crashes + 1))
    fi
  done < <(reports_left)
  echo "$crashes"
}
reports_left() { find "$logs" -type f 2>/dev/null | sort; }

status=0
(cd "$build_dir" && ctest --output-on-failure -j"$jobs" "$@") || status=$?
crashes=$(set_aside_tracer_crashes)
if [ "$crashes" -gt 0 ] && [ "$status" -ne 0 ] && [ -z "$(reports_left)" ]; then
  failed_list="$build_dir/Testing/Temporary/LastTestsFailed.log"
  n_failed=0
  [ -f "$failed_list" ] && n_failed=$(grep -c . "$failed_list")
  if [ "$n_failed" -ge 1 ] && [ "$n_failed" -le "$crashes" ]; then
    echo "ci: $crashes tracer crash(es), $n_failed failed test(s); running them once more: $(cut -d: -f2 "$failed_list" | tr '\n' ' ')"
    status=0
    (cd "$build_dir" && ctest --output-on-failure "$@" --rerun-failed) || status=$?
    if [ "$(set_aside_tracer_crashes)" -gt 0 ]; then
      echo "ci: the rerun crashed LeakSanitizer's tracer again"
      status=1
    fi
  fi
fi

reports=$(reports_left)
if [ -n "$reports" ]; then
  echo "ci: sanitizer reports:"
  for f in $reports; do echo "=== $f"; cat "$f"; done
  status=1
fi
exit "$status"
