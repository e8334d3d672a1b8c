#!/usr/bin/env bash
# .ci/asan_ctest.sh on a toy ctest project whose tests play each case: a test that fails
# once through LeakSanitizer's tracer crash and then passes is rerun and passes; one whose
# tracer crashes whenever the leak check is on passes in the last run without it (the other
# ASan options kept); one that then shows an ASan error, one that fails even without the leak
# check, one with a real report, one report left by a passing test, and more failures than
# crashes all fail; a tracer crash in a passing test's child is set aside.
set -uo pipefail
root="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
crash_report="$root/tests/static/sanitizer_reports/tracer_crash.asan"
leak_report="$root/tests/static/sanitizer_reports/leak.asan"
overflow_report="$root/tests/static/sanitizer_reports/heap_overflow.asan"

mkdir -p "$work/src"
# play.sh KIND: writes the report its case needs into $LOGS and exits as that case does.
cat > "$work/src/play.sh" <<'PLAY'
#!/usr/bin/env bash
kind="$1"; marker="$STATE/$kind.ran"; first=1; [ -e "$marker" ] && first=0; touch "$marker"
# Reports go where ASAN_OPTIONS's last log_path says, as the runtime's would.
LOGS=$(dirname "$(printf '%s\n' "$ASAN_OPTIONS" | tr ':' '\n' | sed -n 's/^log_path=//p' | tail -n 1)")
case "$kind" in
  crash_once) [ "$first" = 1 ] && { cp "$CRASH" "$LOGS/asan.$$"; exit 134; }; exit 0 ;;
  crash_always) cp "$CRASH" "$LOGS/asan.$$"; exit 134 ;;
  crash_when_leak_checked)
    case "$ASAN_OPTIONS" in *halt_on_error=1*:detect_leaks=0) exit 0 ;; esac
    cp "$CRASH" "$LOGS/asan.$$"; exit 134 ;;
  crash_then_asan_error)
    case "$ASAN_OPTIONS" in *:detect_leaks=0) cp "$OVERFLOW" "$LOGS/asan.$$"; exit 134 ;; esac
    cp "$CRASH" "$LOGS/asan.$$"; exit 134 ;;
  fail_always) exit 1 ;;
  leak) cp "$LEAK" "$LOGS/asan.$$"; exit 134 ;;
  leak_in_child) cp "$LEAK" "$LOGS/asan.$$"; exit 0 ;;
  crash_in_child) cp "$CRASH" "$LOGS/asan.$$"; exit 0 ;;
  pass) exit 0 ;;
esac
PLAY
cat > "$work/src/CMakeLists.txt" <<'CM'
cmake_minimum_required(VERSION 3.16)
project(toy NONE)
enable_testing()
foreach(kind crash_once crash_always crash_when_leak_checked crash_then_asan_error fail_always leak leak_in_child crash_in_child pass)
  add_test(NAME ${kind} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/play.sh ${kind})
endforeach()
CM
cmake -S "$work/src" -B "$work/build" >/dev/null || { echo "FAIL: toy project does not configure"; exit 1; }

failures=0
# expect NAME FAILS(0|1) EXPECTED_SET_ASIDE TEST_REGEX
expect() {
  local logs="$work/logs_$1"
  rm -rf "$logs" "$logs.tracer-crashes" "$work/state_$1"; mkdir -p "$logs" "$work/state_$1"
  ASAN_OPTIONS="halt_on_error=1:log_path=$logs/asan" STATE="$work/state_$1" CRASH="$crash_report" LEAK="$leak_report" \
    OVERFLOW="$overflow_report" \
    bash "$root/.ci/asan_ctest.sh" "$work/build" "$logs" 2 -R "$4" > "$work/out_$1" 2>&1
  local got=$? set_aside failed=0
  [ "$got" -ne 0 ] && failed=1
  set_aside=$(find "$logs.tracer-crashes" -maxdepth 1 -type f 2>/dev/null | wc -l)
  if [ "$failed" -ne "$2" ] || [ "$set_aside" -ne "$3" ]; then
    echo "FAIL: $1: exit $got (expected $([ "$2" = 0 ] && echo 0 || echo non-zero)), $set_aside set aside (expected $3)"; cat "$work/out_$1"
    failures=$((failures + 1))
  fi
}
ok=0; fail=1
expect crash_once_is_rerun_and_passes   $ok   1 '^(crash_once|pass)$'
expect crash_whenever_leak_checked_passes_unchecked $ok 2 '^(crash_when_leak_checked|pass)$'
expect asan_error_without_the_leak_check_fails $fail 2 '^crash_then_asan_error$'
expect crash_even_without_the_leak_check_fails $fail 2 '^crash_always$'
expect real_leak_fails_without_rerun    $fail 0 '^leak$'
expect leak_in_a_passing_child_fails    $fail 0 '^leak_in_child$'
expect crash_with_a_real_leak_fails     $fail 1 '^(crash_once|leak)$'
expect more_failures_than_crashes_fail  $fail 1 '^(crash_once|fail_always)$'
expect crash_in_a_passing_child_passes  $ok   1 '^(crash_in_child|pass)$'
expect all_passing_passes               $ok   0 '^pass$'
# The run before the unchecked one logged the crash again, elsewhere, and printed it.
out="$work/out_crash_whenever_leak_checked_passes_unchecked"
if ! grep -q '^ci: LeakSanitizer diagnostics' "$out" || ! grep -q '^Tracer caught signal 11' "$out" ||
   [ -z "$(find "$work/logs_crash_whenever_leak_checked_passes_unchecked.tracer-crashes/diagnostics" -name 'asan.*')" ]; then
  echo "FAIL: the thread-log run's crash report is not printed from .tracer-crashes/diagnostics"; cat "$out"
  failures=$((failures + 1))
fi
[ "$failures" -eq 0 ] && echo "ok: 10 cases" || exit 1
