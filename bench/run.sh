#!/usr/bin/env bash
# Runs the benchmarks in one go and writes bench/results/{projection.txt,bake.md,bake.csv,memory.md}
# and, through bench/strategies.sh, strategies.{md,csv,svg} (run time against error).
#   bench/run.sh            4096×2048 maps
#   bench/run.sh --large    also 8192×4096 maps
# Maps are generated once into ${BENCH_MAPS:-build/bench-maps} (never committed).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
command -v /usr/bin/time >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y -q time >&2; }
out=bench/results
maps=${BENCH_MAPS:-build/bench-maps}
mkdir -p "$out" "$maps"

{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  ./build/bench/bench_projection --benchmark_min_time=0.5
} | tee "$out/projection.txt"

./build/bench/bench_bake --dir "$maps" --csv "$out/bake.csv" --runs 5 "$@" | tee "$out/bake.md"

{
  echo "| map | peak RSS (MiB) | wall (s) |"
  echo "|---|---|---|"
  for f in testdata/sample_sky.exr "$maps"/*; do
    /usr/bin/time -f "%M %e" -o /tmp/shprobe-time ./build/shprobe bake "$f" -o /dev/null -q
    read -r kib secs < /tmp/shprobe-time
    echo "| $(basename "$f") | $((kib / 1024)) | $secs |"
  done
} | tee "$out/memory.md"

# Run time against error (bench_strategies, its own maps; about 5 minutes on 2 idle cores).
bash bench/strategies.sh --no-build
