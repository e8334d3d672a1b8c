#!/usr/bin/env bash
# .ci/lsan_tracer_crash.sh must recognise LeakSanitizer's tracer crash (the report CI met,
# verbatim) and nothing else: a leak, an ASan error, the crash followed by a leak report, a
# tracer death on another signal and an empty file are real failures, never rerun.
set -uo pipefail
root="$1"
classify="$root/.ci/lsan_tracer_crash.sh"
reports="$root/tests/static/sanitizer_reports"
failures=0
expect() {  # expect EXIT_CODE FILE
  bash "$classify" "$2"; local got=$?
  if [ "$got" -ne "$1" ]; then echo "FAIL: $(basename "$2"): exit $got, expected $1"; failures=$((failures + 1)); fi
}
expect 0 "$reports/tracer_crash.asan"
expect 1 "$reports/leak.asan"
expect 1 "$reports/heap_overflow.asan"
expect 1 "$reports/tracer_crash_then_leak.asan"
expect 1 "$reports/tracer_other_signal.asan"
empty=$(mktemp); expect 1 "$empty"; rm -f "$empty"
expect 1 /nonexistent/report
[ "$failures" -eq 0 ] && echo "ok: 7 reports classified" || exit 1
