#!/usr/bin/env bash
# The direct readers against OpenImageIO, process against process: for a lat-long Radiance .hdr and
# PFM map at 4096x2048 and 8192x4096, the wall time and peak RSS (median of READERS_RUNS, default 3,
# the commands taking turns) of
#   - decode: `bench_bake --decode MAP`, a process that only decodes the file with OpenImageIO
#     (ImageInput::open and read_image of R, G, B as float);
#   - bake:   `shprobe bake MAP -o /dev/null -q` (order 2 + the truncation estimate, every core);
#   - before: the same bake by SHPROBE_BASELINE, when set (a build that reads both with OpenImageIO).
# Writes bench/results/readers.md and readers.csv. Maps are made by build/bench/make_layouts into
# ${BENCH_MAPS:-build/bench-maps}/readers and kept. On 2 cores: about a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SHPROBE:-build/shprobe}
baseline=${SHPROBE_BASELINE:-}
runs=${READERS_RUNS:-3}
maps=${BENCH_MAPS:-build/bench-maps}/readers
out=bench/results
mkdir -p "$out" "$maps"
. bench/common.sh
need /usr/bin/time time

for w in 4096 8192; do
  for f in hdr pfm; do
    [ -f "$maps/$w/$f/latlong.$f" ] || build/bench/make_layouts "$maps/$w/$f" "$w" "$f" > /dev/null
  done
done

# "peak-KiB wall-s" of one run
once() { /usr/bin/time -f "%M %e" -o /tmp/shprobe-readers-time "$@" > /dev/null 2>&1; cat /tmp/shprobe-readers-time; }
median_of() { sort -k2 -g | sed -n "$(((runs + 1) / 2))p"; }

{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); median of $runs runs"
  echo
  echo "| map | size | decode (s) | decode RSS (MiB) | bake (s) | bake RSS (MiB) | bake / decode |$([ -n "$baseline" ] && echo " before: bake (s) | before: RSS (MiB) |")"
  echo "|---|---|---|---|---|---|---|$([ -n "$baseline" ] && echo "---|---|")"
} > "$out/readers.md"
echo "format,width,height,decode_s,decode_kib,bake_s,bake_kib,before_s,before_kib" > "$out/readers.csv"
for w in 4096 8192; do
  for f in hdr pfm; do
    map=$maps/$w/$f/latlong.$f
    d=() b=() o=()
    for ((i = 0; i < runs; i++)); do
      d+=("$(once build/bench/bench_bake --decode "$map")")
      b+=("$(once "$bin" bake "$map" -o /dev/null -q)")
      [ -n "$baseline" ] && o+=("$(once "$baseline" bake "$map" -o /dev/null -q)")
    done
    read -r dk ds <<< "$(printf '%s\n' "${d[@]}" | median_of)"
    read -r bk bs <<< "$(printf '%s\n' "${b[@]}" | median_of)"
    line="| .$f | ${w}x$((w / 2)) | $ds | $((dk / 1024)) | $bs | $((bk / 1024)) | $(awk -v a="$bs" -v b="$ds" 'BEGIN { printf "%.2f", a / b }') |"
    ok="" ob=""
    if [ -n "$baseline" ]; then
      read -r ok ob <<< "$(printf '%s\n' "${o[@]}" | median_of)"
      line="$line $ob | $((ok / 1024)) |"
    fi
    echo "$line" | tee -a "$out/readers.md"
    echo "$f,$w,$((w / 2)),$ds,$dk,$bs,$bk,$ob,$ok" >> "$out/readers.csv"
  done
done
