#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang, ASan + UBSan) in build-fuzz/ and runs each for
# SECONDS_PER_TARGET seconds (default 20), then prints executions and time per target.
# A crash, a sanitizer report, a leak, an input slower than 10 s or one needing more than 2 GiB is
# copied into testdata/fuzz-regressions/<target>/ (the regression test replays it) and fails the run.
#     scripts/fuzz.sh            # 20 s per target
#     scripts/fuzz.sh 300        # the longer run (tests/README.md, "Fuzzing")
#     FUZZ_TARGETS="lights result" scripts/fuzz.sh 60
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
targets=(${FUZZ_TARGETS:-lights result manifest image})
build_dir=${FUZZ_BUILD_DIR:-build-fuzz}

SETUP_FUZZ=1 bash scripts/setup.sh
start=$(date +%s)
CC=clang CXX=clang++ cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSHPROBE_FUZZ=ON \
  -DSHPROBE_BUILD_TESTS=OFF -DSHPROBE_BUILD_BENCH=OFF >&2
cmake --build "$build_dir" --target shprobe_fuzzers -j"$(nproc)" >&2
echo "fuzz: built in $(($(date +%s) - start)) s" >&2

# The working corpus of each target starts from the committed seeds, the matching files of testdata/
# and the regressions; libFuzzer adds what it finds to build-fuzz/corpus/<target>/ (kept between runs).
seed_files() {
  case "$1" in
    lights) ls testdata/lights_*.json ;;
    result) ls testdata/golden/*.json ;;
    image) ls testdata/*.exr ;;
  esac
}

summary=()
failed=()
for t in "${targets[@]}"; do
  corpus=$build_dir/corpus/$t
  artifacts=$build_dir/artifacts/$t
  rm -rf "$artifacts"
  mkdir -p "$corpus" "$artifacts" "testdata/fuzz-regressions/$t"
  seed_files "$t" | xargs -r cp -t "$corpus"
  log=$build_dir/fuzz-$t.log
  dict=-dict=fuzz/dict/json.dict
  [ "$t" = image ] && dict=-dict=fuzz/dict/image.dict
  echo "fuzz: $t for $seconds s (log: $log)" >&2
  status=0
  # Leaks are looked for at exit only: OpenImageIO keeps per-thread caches that look like leaks
  # between inputs.
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$build_dir/fuzz/fuzz_$t" "$dict" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "$corpus" "fuzz/seeds/$t" "testdata/fuzz-regressions/$t" \
    > "$log" 2>&1 || status=$?
  # "Done 123456 runs in 21 second(s)" ends a run that reached its time; a crash ends without it.
  done_line=$(grep -E '^Done [0-9]+ runs in [0-9]+ second' "$log" | tail -1 || true)
  if [ -n "$done_line" ]; then
    runs=$(echo "$done_line" | awk '{print $2}')
    secs=$(echo "$done_line" | awk '{print $5}')
  else
    runs=$(grep -E '^stat::number_of_executed_units:' "$log" | awk '{print $2}' | tail -1 || true)
    secs="?"
  fi
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | awk '{print $2}' || true)
  line=$(printf '%-9s %12s runs in %5s s  (%s execs/s, coverage %s, corpus %s files)' "$t" "${runs:-?}" "$secs" \
    "$([ -n "${runs:-}" ] && [ "$secs" != "?" ] && [ "$secs" -gt 0 ] && echo $((runs / secs)) || echo ?)" "${cov:-?}" \
    "$(ls "$corpus" | wc -l)")
  if [ "$status" -ne 0 ]; then
    found=0
    for a in "$artifacts"/*; do
      [ -f "$a" ] || continue
      cp "$a" "testdata/fuzz-regressions/$t/"
      echo "fuzz: $t: kept $(basename "$a") in testdata/fuzz-regressions/$t/" >&2
      found=1
    done
    [ "$found" -eq 1 ] || echo "fuzz: $t: exit status $status and no artifact" >&2
    grep -E 'ERROR: |SUMMARY: |runtime error|uncaught exception|what\(\)' "$log" | head -5 >&2 || true
    line="$line  FAILED (exit $status, see $log)"
    failed+=("$t")
  fi
  summary+=("$line")
done

echo "fuzz summary ($seconds s per target):"
printf '  %s\n' "${summary[@]}"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: failed: ${failed[*]}; the inputs are in testdata/fuzz-regressions/ (replayed by shprobe_tests)" >&2
  exit 1
fi
