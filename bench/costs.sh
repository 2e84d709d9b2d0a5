#!/usr/bin/env bash
# What the options cost against the plain bake of the same map, process against process: a 4096x2048
# lat-long map as half-ZIP OpenEXR and as Radiance .hdr (made by build/bench/make_layouts), each baked
#   plain                  shprobe bake MAP -o OUT.json -q
#   --max-error 0.02       full resolution at this size (no downsample factor has a bound <= 0.02)
#   --max-error 0.001      a tight E: full resolution
#   --max-error 0.05       a x2 downsample while the map streams
#   --max-error 0.2        a x8 downsample
#   --preview P.png        the picture, its reference spheres included
#   --reference R.exr      the reference map (and --measure-error, which it implies)
# COSTS_RUNS rounds (default 5); in each round every command runs once, the commands taking turns
# (the first of a round moves on by one each round); the figure is each command's median wall time,
# and the ratio its median over the plain bake's. Writes bench/results/costs.md. On 2 cores: about
# 1.5 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/common.sh
bin=${SHPROBE:-build/shprobe}
runs=${COSTS_RUNS:-5}
maps=${BENCH_MAPS:-build/bench-maps}/layouts  # shared with bench/layouts.sh
work=build/bench-costs
out=bench/results/costs.md
need jq jq
mkdir -p "$maps" "$work" bench/results
[ -f "$maps/exr-half/latlong.exr" ] || build/bench/make_layouts "$maps/exr-half" 4096 exr-half > /dev/null
[ -f "$maps/hdr/latlong.hdr" ] || build/bench/make_layouts "$maps/hdr" 4096 hdr > /dev/null

names=(plain "max-error 0.02" "max-error 0.001" "max-error 0.05" "max-error 0.2" preview reference)
options=("" "--max-error 0.02" "--max-error 0.001" "--max-error 0.05" "--max-error 0.2" "--preview $work/preview.png" "--reference $work/reference.exr")

# seconds of one run of a command (its output dropped; a failure stops the script)
seconds() {
  local s e
  s=$(date +%s.%N)
  "$@" > /dev/null 2>&1 || { echo "costs.sh: failed: $*" >&2; exit 1; }
  e=$(date +%s.%N)
  awk -v a="$s" -v b="$e" 'BEGIN { printf "%.3f", b - a }'
}
median_of() { tr ' ' '\n' | sed '/^$/d' | sort -g | sed -n "$(((runs + 1) / 2))p"; }
# what --max-error chose, from the result's max_error block
chosen() {
  "$bin" bake "$1" $2 -o "$work/result.json" -q
  jq -r '.max_error | "\(.strategy)\(if .factor > 1 then " x\(.factor)" else "" end), \(.projected.width)x\(.projected.height)"' "$work/result.json"
}

{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); median of $runs interleaved runs"
  echo
  echo "| map | plain (s) | max-error 0.02 | max-error 0.001 | max-error 0.05 | max-error 0.2 | preview | reference |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$out"
for f in exr hdr; do
  map=$maps/$([ "$f" = exr ] && echo exr-half || echo hdr)/latlong.$f
  declare -A times=()
  for ((round = 0; round < runs; round++)); do
    for ((k = 0; k < ${#names[@]}; k++)); do
      i=$(((k + round) % ${#names[@]}))
      # shellcheck disable=SC2086
      times[$i]+="$(seconds "$bin" bake "$map" -o "$work/out.json" -q ${options[$i]}) "
    done
  done
  plain=$(median_of <<< "${times[0]}")
  line="| $(basename "$map") ($([ $f = exr ] && echo "half ZIP" || echo "RLE RGBE")) | $plain |"
  for ((i = 1; i < ${#names[@]}; i++)); do
    m=$(median_of <<< "${times[$i]}")
    line="$line $(ratio "$m" "$plain")× ($m s) |"
  done
  echo "$line" | tee -a "$out"
  unset times
done
{
  echo
  echo "What --max-error chose (strategy, projected size):"
  echo
  for e in 0.02 0.001 0.05 0.2; do echo "- E = $e: $(chosen "$maps/exr-half/latlong.exr" "--max-error $e")"; done
} | tee -a "$out"
