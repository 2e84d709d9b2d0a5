#!/usr/bin/env bash
# Runs the benchmarks in one go and writes bench/results/:
#   projection.txt, projection.md   the projection kernel and projector (order 1 … 8, 1 and 2 threads)
#   bake.md, bake.csv               bake against decode, 4096×2048 and 8192×4096
#   lights.txt, lights_cli.md       folding 1 … 1 000 000 lights; render-time evaluation; the CLI
#   skip_work.md                    what a scene doesn't need costs nothing (bench/skip_work.sh)
#   mip_levels.md                   --max-error reads a mip-mapped file at the level it needs (bench/mip_levels.sh)
#   memory.md, memory.csv           peak RSS of the CLI as the map grows (bench/memory.sh)
#   json_memory.md                  peak RSS and time on large and hostile JSON (bench/json_memory.sh)
#   readers.md, readers.csv         .hdr and PFM bakes against an OpenImageIO decode process (bench/readers.sh)
#   costs.md                        --max-error, --preview and --reference against the plain bake (bench/costs.sh)
#   layouts.md, layouts.csv         one map in every layout, as half-ZIP EXR and .hdr, over the lat-long bake (bench/layouts.sh)
#   structures.md                   many OpenEXR parts and TIFF directories: time and peak RSS (bench/structures.sh)
#   strategies.md, .csv, .svg       run time against error (bench/strategies.sh)
#   bench/run.sh            everything
#   bench/run.sh --small    bake against decode at 4096×2048 only
# Maps are generated once into ${BENCH_MAPS:-build/bench-maps} (never committed).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out=bench/results
maps=${BENCH_MAPS:-build/bench-maps}
mkdir -p "$out" "$maps"
sizes=--large
[ "${1:-}" = --small ] && sizes=
elapsed() { echo "run.sh: $1 took $((SECONDS - $2)) s" >&2; }

t0=$SECONDS
{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  ./build/bench/bench_projection --benchmark_min_time=0.3 --benchmark_repetitions=5 --benchmark_enable_random_interleaving=true --benchmark_report_aggregates_only=true --table="$out/projection.md"
} | tee "$out/projection.txt"
elapsed projection $t0

t0=$SECONDS
./build/bench/bench_bake --dir "$maps" --csv "$out/bake.csv" --runs 3 $sizes | tee "$out/bake.md"
elapsed bake $t0

t0=$SECONDS
./build/bench/bench_lights | tee "$out/lights.txt"
lights=build/bench-skip/lights_1m.json
mkdir -p build/bench-skip
./build/bench/bench_lights --write-scene "$lights" 1000000
{
  echo "| lights-only CLI bake of 1 000 000 lights ($(du -m "$lights" | cut -f1) MiB of JSON) | wall (s) | peak RSS (MiB) | result (MiB) |"
  echo "|---|---|---|---|"
  for run in 1 2 3; do
    /usr/bin/time -f "%e %M" -o /tmp/shprobe-time ./build/shprobe bake --lights "$lights" -o build/bench-skip/lights_1m_result.json -q
    read -r secs kib < /tmp/shprobe-time
    echo "| run $run | $secs | $((kib / 1024)) | $(du -m build/bench-skip/lights_1m_result.json | cut -f1) |"
  done
} | tee "$out/lights_cli.md"
elapsed lights $t0

t0=$SECONDS
bash bench/skip_work.sh 3
elapsed skip_work $t0

t0=$SECONDS
bash bench/mip_levels.sh 3
elapsed mip_levels $t0

# Peak memory as the map grows (bench/memory.sh: about 5 minutes on 2 cores the first time, maps kept).
t0=$SECONDS
bash bench/memory.sh
elapsed memory $t0

# Large and hostile JSON inputs (bench/json_memory.sh: about a minute on 2 cores, inputs kept).
t0=$SECONDS
bash bench/json_memory.sh
elapsed json_memory $t0

# Radiance and PFM files read directly, process against process (bench/readers.sh: about a minute).
t0=$SECONDS
bash bench/readers.sh
elapsed readers $t0

# What --max-error, --preview and --reference cost against the plain bake (bench/costs.sh: about 1.5 minutes).
t0=$SECONDS
bash bench/costs.sh
elapsed costs $t0

# One map's content in every layout and two formats, each bake over the lat-long's (bench/layouts.sh:
# about 3 minutes the first time, maps kept).
t0=$SECONDS
bash bench/layouts.sh
elapsed layouts $t0

# Files whose cost is in their structure: many OpenEXR parts, many TIFF directories (bench/structures.sh:
# about 2 minutes the first time, files kept).
t0=$SECONDS
bash bench/structures.sh
elapsed structures $t0

# Run time against error (bench_strategies, its own maps; about 5 minutes on 2 idle cores).
t0=$SECONDS
bash bench/strategies.sh --no-build
elapsed strategies $t0
