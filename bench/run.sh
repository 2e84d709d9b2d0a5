#!/usr/bin/env bash
# Runs the benchmarks in one go and writes bench/results/{projection.txt,bake.md,bake.csv,memory.md,memory.csv}.
#   bench/run.sh            4096×2048 maps
#   bench/run.sh --large    also 8192×4096 maps
# Maps are generated once into ${BENCH_MAPS:-build/bench-maps} (never committed).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out=bench/results
maps=${BENCH_MAPS:-build/bench-maps}
mkdir -p "$out" "$maps"

{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  ./build/bench/bench_projection --benchmark_min_time=0.5
} | tee "$out/projection.txt"

./build/bench/bench_bake --dir "$maps" --csv "$out/bake.csv" --runs 5 "$@" | tee "$out/bake.md"

# Peak memory as the map grows (bench/memory.sh: about 5 minutes on 2 cores, maps kept).
bash bench/memory.sh
