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
# tests run once more and that rerun decides. If they fail again only through the crash, the
# leak check cannot be done in them on this machine: after a diagnostic run with LeakSanitizer's
# thread log (it decides nothing), a last run with AddressSanitizer and UBSan but without
# LeakSanitizer (detect_leaks=0) decides, and the log names them. Any other
# report, or more failures than crashes, fails as before.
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
failed_list="$build_dir/Testing/Temporary/LastTestsFailed.log"

# True when the last run failed only through tracer crashes: $1 crashes set aside, the run's
# status $2, no other report left, and 1..$1 failed tests.
failed_only_by_tracer_crashes() {
  [ "$1" -gt 0 ] && [ "$2" -ne 0 ] && [ -z "$(reports_left)" ] || return 1
  local n_failed=0
  [ -f "$failed_list" ] && n_failed=$(grep -c . "$failed_list")
  [ "$n_failed" -ge 1 ] && [ "$n_failed" -le "$1" ]
}

# For whoever looks into the crash: the failed tests once more with LeakSanitizer's thread
# log (the ranges it logs last before the tracer dies narrow down which one it was scanning),
# into REPORT_DIR.tracer-crashes/diagnostics; each crash report's tail is printed. This run
# decides nothing, and the failed-test list is kept for the run after it.
print_tracer_diagnostics() {
  local diag="$crash_dir/diagnostics" saved f
  mkdir -p "$diag"
  saved=$(cat "$failed_list")
  (cd "$build_dir" && ASAN_OPTIONS="${ASAN_OPTIONS:-}:log_path=$diag/asan" \
    UBSAN_OPTIONS="${UBSAN_OPTIONS:-}:log_path=$diag/ubsan" \
    LSAN_OPTIONS="${LSAN_OPTIONS:-}:verbosity=1:log_threads=1" \
    ctest "$@" --rerun-failed > "$diag/ctest.log" 2>&1) || true
  printf '%s\n' "$saved" > "$failed_list"
  echo "ci: LeakSanitizer diagnostics (each crash report's last lines but ASan's (un)poisoning log; all in $diag):"
  while IFS= read -r f; do
    grep -q 'Tracer caught signal' "$f" || continue
    echo "=== $f"
    grep -v -E '==[0-9]+==(un)?poisoning: ' "$f" | tail -n 16
  done < <(find "$diag" -type f -name 'asan.*' | sort)
}
failed_names() { cut -d: -f2 "$failed_list" | paste -sd' '; }

status=0
(cd "$build_dir" && ctest --output-on-failure -j"$jobs" "$@") || status=$?
crashes=$(set_aside_tracer_crashes)
if failed_only_by_tracer_crashes "$crashes" "$status"; then
  echo "ci: $crashes tracer crash(es); running the failed test(s) once more: $(failed_names)"
  status=0
  (cd "$build_dir" && ctest --output-on-failure "$@" --rerun-failed) || status=$?
  crashes=$(set_aside_tracer_crashes)
  if failed_only_by_tracer_crashes "$crashes" "$status"; then
    # The tracer crashes in these tests every time on this machine, so their leak check
    # cannot be done here. One last run keeps AddressSanitizer and UBSan on and leaves out
    # only the leak check; it decides. A tracer crash cannot happen in it: any report fails.
    names=$(failed_names)
    echo "ci: the tracer crashed again: LeakSanitizer cannot check $names on this machine;" \
      "running them once more with ASan and UBSan but without the leak check (detect_leaks=0)"
    print_tracer_diagnostics "$@"
    status=0
    (cd "$build_dir" && ASAN_OPTIONS="${ASAN_OPTIONS:-}:detect_leaks=0" \
      ctest --output-on-failure "$@" --rerun-failed) || status=$?
    [ "$status" -eq 0 ] && echo "ci: passed under ASan and UBSan, not leak-checked: $names"
  elif [ "$crashes" -gt 0 ] && [ "$status" -ne 0 ]; then
    echo "ci: the rerun crashed LeakSanitizer's tracer again, and failed otherwise too"
  fi
fi

reports=$(reports_left)
if [ -n "$reports" ]; then
  echo "ci: sanitizer reports:"
  for f in $reports; do echo "=== $f"; cat "$f"; done
  status=1
fi
exit "$status"
