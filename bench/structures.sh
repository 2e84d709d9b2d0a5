#!/usr/bin/env bash
# Time and peak memory of files whose cost is in their structure: an OpenEXR file of 100 000 parts
# (36 MB) and a TIFF of 4000 directories (0.8 MB), both beyond shprobe's caps, and files at the caps
# (1024 parts, 64 directories), which are baked. Each part or directory is a 2x1 float image.
# `shprobe bake FILE -o /dev/null -q` under `/usr/bin/time -f '%e %M'` (wall seconds, peak KiB).
# Writes bench/results/structures.md.
#   bench/structures.sh                                          # after scripts/build.sh
#   SHPROBE_BASELINE=/path/to/old/shprobe bench/structures.sh    # adds that binary's figures ("before");
#       its OpenImageIO module is taken from beside it (SHPROBE_BASELINE_MODULE to say otherwise)
# Files are made by build/bench/make_structures into ${BENCH_MAPS:-build/bench-maps}/structures and kept
# (the 4000-directory TIFF takes OpenImageIO's writer about a minute). One run each: the figures differ
# by seconds, not percent.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SHPROBE:-build/shprobe}
baseline=${SHPROBE_BASELINE:-}
baseline_module=${SHPROBE_BASELINE_MODULE:-$(dirname "${baseline:-.}")/shprobe-oiio.so}
maps=${BENCH_MAPS:-build/bench-maps}/structures
out=bench/results
mkdir -p "$out" "$maps"
command -v /usr/bin/time >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y -q time >&2; }

make() {  # kind file count
  [ -f "$maps/$2" ] || { echo "structures: generating $2" >&2; build/bench/make_structures "$1" "$maps/$2" "$3"; }
}
make exr-parts parts_100000.exr 100000
make exr-parts parts_1024.exr 1024
make tiff-subimages directories_4000.tif 4000
make tiff-subimages directories_64.tif 64

# "exit wall-seconds peak-MiB" of one bake.
measure() {  # binary module file
  local rc=0
  SHPROBE_OIIO_MODULE=$2 /usr/bin/time -f '%e %M' -o /tmp/shprobe-structures-time "$1" bake "$3" -o /dev/null -q 2>/dev/null || rc=$?
  read -r secs kib < <(tail -1 /tmp/shprobe-structures-time)
  echo "$rc $secs $((kib / 1024))"
}

header="| file | bytes | exit | wall (s) | peak RSS (MiB) |"
rule="|---|---|---|---|---|"
if [ -n "$baseline" ]; then
  header="$header before: exit | before: wall (s) | before: peak RSS (MiB) |"
  rule="$rule---|---|---|"
fi
{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); one run each"
  echo
  echo "$header"
  echo "$rule"
} > "$out/structures.md"
for f in parts_100000.exr parts_1024.exr directories_4000.tif directories_64.tif; do
  read -r rc secs mib <<< "$(measure "$bin" "$(dirname "$bin")/shprobe-oiio.so" "$maps/$f")"
  line="| $f | $(stat -c %s "$maps/$f") | $rc | $secs | $mib |"
  if [ -n "$baseline" ]; then
    read -r rc secs mib <<< "$(measure "$baseline" "$baseline_module" "$maps/$f")"
    line="$line $rc | $secs | $mib |"
  fi
  echo "$line" | tee -a "$out/structures.md"
done
