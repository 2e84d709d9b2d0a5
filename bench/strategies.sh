#!/usr/bin/env bash
# Run time against error (bench_strategies): writes bench/results/strategies.{md,csv,svg}.
#   bench/strategies.sh              lat-long up to 8192×4096, cube faces up to 2048, probes up to 4096
#   bench/strategies.sh --no-build   skip scripts/build.sh (bench/run.sh has just built)
# Extra arguments go to bench_strategies (--max-height H, --runs N). The maketx files of the full sky
# maps are kept in ${BENCH_STRATEGY_MAPS:-build/bench-strategy-maps} (never committed) and reused by
# later runs — not in bench/run.sh's map directory, whose every file run.sh bakes for memory.md.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = --no-build ]; then shift; else bash scripts/build.sh; fi
command -v maketx >/dev/null || { echo "strategies.sh: maketx not found (Debian: openimageio-tools, scripts/setup.sh)" >&2; exit 1; }
out=bench/results
maps=${BENCH_STRATEGY_MAPS:-build/bench-strategy-maps}
mkdir -p "$out" "$maps"
start=$(date +%s)
./build/bench/bench_strategies --dir "$maps" --out "$out" "$@"
echo "strategies.sh: $(( $(date +%s) - start )) s; wrote $out/strategies.md, strategies.csv, strategies.svg" >&2
