#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=build-asan BUILD_TYPE=RelWithDebInfo bash scripts/build.sh -DSHPROBE_SANITIZE=ON -DSHPROBE_BUILD_BENCH=OFF
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1
status=0
ctest --test-dir build-asan --output-on-failure -j"$(nproc)" --timeout 1800 || status=$?
[ "$status" = 0 ] && exit 0

# LeakSanitizer's stop-the-world tracer can itself crash while it checks a process at its exit
# ("Tracer caught signal 11" then "LeakSanitizer has encountered a fatal error": a fault of the
# sanitizer runtime, intermittent, not a leak report). A test that failed with that message is run
# once more; any other failure, or a second failure, fails the run.
tmp=build-asan/Testing/Temporary
[ -f "$tmp/LastTestsFailed.log" ] || exit "$status"
mapfile -t failed < <(sed -n 's/^[0-9]*:\(.*\)$/\1/p' "$tmp/LastTestsFailed.log")
again=()
for name in "${failed[@]}"; do
  # The test's output in LastTest.log: from its "Testing: NAME" line to its "end of output" line.
  if awk -v n="$name" '$0 ~ /Testing: / && index($0, "Testing: " n) && length($0) == index($0, "Testing: " n) + length("Testing: " n) - 1 { on = 1 }
                       on && /LeakSanitizer has encountered a fatal error/ { hit = 1 }
                       on && /end of output/ { on = 0 }
                       END { exit !hit }' "$tmp/LastTest.log"; then
    again+=("$name")
  else
    exit "$status"
  fi
done
echo "test-sanitized.sh: LeakSanitizer's tracer crashed at the exit of ${#again[@]} test(s); running them once more: ${again[*]}" >&2
regex=$(printf '%s\n' "${again[@]}" | sed 's/[][\.*^$()+?{}|]/\\&/g' | paste -sd'|')
ctest --test-dir build-asan --output-on-failure --timeout 1800 -R "^($regex)\$"
