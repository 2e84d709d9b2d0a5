#!/usr/bin/env bash
# The speed of two builds side by side, in one run: bench/run.sh's projection part (bench_projection)
# and its bake-against-decode part (bench_bake), each run ROUNDS times, the two builds alternating
# benchmark by benchmark, so that both see the same machine. Prints a markdown table per part: the median of each figure per
# build and new / old.
#     bench/compare-builds.sh OLD_BUILD_DIR NEW_BUILD_DIR [ROUNDS]     (default 3 rounds)
# The build directories hold bench/bench_projection and bench/bench_bake (Release). Needs python3.
set -euo pipefail
cd "$(dirname "$0")/.."
old=$(realpath "$1")
new=$(realpath "$2")
rounds=${3:-3}
maps=${BENCH_MAPS:-build/bench-maps}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$new/bench/bench_bake" --dir "$maps" --generate --large

# Each benchmark of bench_projection is run by the two builds back to back (which goes first
# alternates from round to round), so that a drift of the machine's speed lands on both alike.
filter='^(RowKernel|Projector|ProjectorHot|CubeProjector)/'
mapfile -t names < <("$new/bench/bench_projection" --benchmark_filter="$filter" --benchmark_list_tests 2>/dev/null | grep -v '^$')
for ((r = 0; r < rounds; r++)); do
  order=(old new); [ $((r % 2)) = 1 ] && order=(new old)
  for name in "${names[@]}"; do
    for build in "${order[@]}"; do
      dir=$old; [ $build = new ] && dir=$new
      "$dir/bench/bench_projection" --benchmark_filter="^${name}\$" --benchmark_min_time=0.5 \
        --benchmark_out="$work/one.json" --benchmark_out_format=json >/dev/null 2>&1
      python3 -c 'import json,sys; b=json.load(open(sys.argv[1]))["benchmarks"]; print(json.dumps(b[0]))' "$work/one.json" \
        >>"$work/projection-$build-$r.jsonl"
    done
  done
  for build in "${order[@]}"; do
    dir=$old; [ $build = new ] && dir=$new
    "$dir/bench/bench_bake" --dir "$maps" --runs 3 --large --csv "$work/bake-$build-$r.csv" >/dev/null
  done
done

python3 - "$work" "$rounds" <<'EOF'
import csv, json, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
def medians(kind, read):
    out = {}
    for build in ("old", "new"):
        values = {}
        for r in range(rounds):
            for key, v in read(f"{work}/{kind}-{build}-{r}"):
                values.setdefault(key, []).append(v)
        out[build] = {k: statistics.median(v) for k, v in values.items()}
    return out
def projection(path):
    for line in open(path + ".jsonl"):
        b = json.loads(line)
        yield b["name"], b["real_time"] / {"ns": 1e6, "us": 1e3, "ms": 1.0, "s": 1e-3}[b["time_unit"]]
def bake(path):
    for row in csv.DictReader(open(path + ".csv")):
        key = f'{row["map"]} {row["width"]}x{row["height"]}'
        yield key + " bake (s)", float(row["bake_s"])
        yield key + " decode (s)", float(row["decode_s"])
        yield key + " bake / decode", float(row["bake_over_decode"])
for title, kind, read in (("bench_projection (real time, ms)", "projection", projection), ("bench_bake", "bake", bake)):
    m = medians(kind, read)
    print(f"\n| {title} | old | new | new / old |\n|---|---|---|---|")
    for key in m["old"]:
        if key in m["new"]:
            o, n = m["old"][key], m["new"][key]
            print(f"| {key} | {o:.4g} | {n:.4g} | {n / o:.3f} |")
EOF
