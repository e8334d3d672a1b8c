#!/usr/bin/env bash
# Usage: lsan_tracer_crash.sh REPORT_FILE
# Exit 0 when the sanitizer report file holds LeakSanitizer's own tracer crash and nothing
# else; exit 1 for any other content (a leak, an ASan or UBSan error, anything extra).
#
# The crash: at exit LeakSanitizer stops the process's threads from a tracer thread to scan
# their stacks; sometimes that tracer itself takes a SIGSEGV ("Tracer caught signal 11"),
# prints a fatal error and aborts before any leak check, so the process exits with 134
# having found nothing. It is a known fault of the sanitizer runtime, not of the program
# (google/sanitizers#1353); on CI's machine it happens in every run of one test's
# `voom render` child, after its output has been written. .ci/asan_ctest.sh (the sanitizer
# stage of .ci/run) reruns a failed test when this is all its reports say.
set -euo pipefail
report="$1"
[ -s "$report" ] || exit 1
grep -q '^Tracer caught signal 11: ' "$report" || exit 1
grep -q '^==[0-9]*==LeakSanitizer has encountered a fatal error\.$' "$report" || exit 1
# Every line must be one of the crash's own lines.
if grep -v -E '^(Tracer caught signal 11: addr=0x[0-9a-f]+ pc=0x[0-9a-f]+ sp=0x[0-9a-f]+|==[0-9]+==LeakSanitizer has encountered a fatal error\.|==[0-9]+==HINT: .*)$' "$report" | grep -q .; then
  exit 1
fi
exit 0
