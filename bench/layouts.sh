#!/usr/bin/env bash
# One map's content in every layout, baked side by side: bench/results/layouts.md and layouts.csv.
# The maps (build/bench/make_layouts, W = 4096: the same procedural sky, each layout at nearly the
# texel count of a 4096x2048 lat-long) in two formats, half-float ZIP OpenEXR and RLE Radiance .hdr:
#   latlong 4096x2048; vcross 2508x3344 and hcross 3344x2508 (faces of 836^2: the image, blank slots
#   included, holds 8.4 Mtexel); hstrip and vstrip, six face files and an OpenEXR cube (EXR only), all
#   with faces of 1182^2; angular and mirror ball 2896^2.
# For each map: the wall time and peak RSS of `shprobe bake MAP -o /dev/null -q` (order 2 with the
# truncation estimate, every core), the median of LAYOUTS_RUNS runs (default 5) in which all the maps
# take turns, and its ratio to the lat-long bake of the same format and to the lat-long EXR bake.
# SHPROBE_BASELINE=BINARY adds the same bakes by another build, in the same rounds.
# Maps go to ${BENCH_MAPS:-build/bench-maps}/layouts and are kept. On 2 cores: about a minute, plus one
# to make the maps.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SHPROBE:-build/shprobe}
baseline=${SHPROBE_BASELINE:-}
runs=${LAYOUTS_RUNS:-5}
maps=${BENCH_MAPS:-build/bench-maps}/layouts
out=bench/results
mkdir -p "$out" "$maps"
. bench/common.sh
need /usr/bin/time time

declare -A ext=([exr-half]=exr [hdr]=hdr)
for f in exr-half hdr; do
  [ -f "$maps/$f/latlong.${ext[$f]}" ] || build/bench/make_layouts "$maps/$f" 4096 "$f" > /dev/null
done

# Case: "format layout input [options]" (the input and options as the command line takes them).
cases=()
for f in exr-half hdr; do
  e=${ext[$f]}
  for l in latlong vcross hcross hstrip vstrip; do cases+=("$f $l $maps/$f/$l.$e"); done
  cases+=("$f faces $maps/$f/faces/{face}.$e")
  [ "$f" = exr-half ] && cases+=("$f exrcube $maps/$f/exrcube.exr")
  cases+=("$f angular $maps/$f/angular.$e --layout angular" "$f mirrorball $maps/$f/mirrorball.$e --layout mirrorball")
done

# "peak-KiB wall-s" of one bake by BINARY
once() {
  local binary=$1; shift
  /usr/bin/time -f "%M %e" -o /tmp/shprobe-layouts-time "$binary" bake "$@" -o /dev/null -q > /dev/null 2>&1 ||
    { echo "layouts.sh: failed: $binary bake $*" >&2; exit 1; }
  cat /tmp/shprobe-layouts-time
}
declare -A times base_times
for ((r = 0; r < runs; r++)); do
  # Every round takes the cases in a different rotation, so that a drift of the machine's speed
  # is spread over all of them.
  n=${#cases[@]}
  for ((k = 0; k < n; k++)); do
    c=${cases[$(((k + r * 5) % n))]}
    read -r f l input opts <<< "$c"
    # shellcheck disable=SC2086
    times[$f $l]+="$(once "$bin" "$input" $opts);"
    # shellcheck disable=SC2086
    [ -n "$baseline" ] && base_times[$f $l]+="$(once "$baseline" "$input" $opts);"
  done
done

# median "KiB s" of a list "KiB s;KiB s;…"
median_of() { tr ';' '\n' <<< "$1" | grep . | sort -k2 -g | sed -n "$(((runs + 1) / 2))p"; }
# millions of texels in a map (six times one face for face files), from OpenImageIO's header read
texels() {
  local file=${1//\{face\}/px} faces=1
  [ "$file" = "$1" ] || faces=6
  oiiotool --info "$file" | awk -v n=$faces '{ for (i = 1; i <= NF; i++) if ($(i + 1) == "x") { printf "%.2f", n * $i * $(i + 2) / 1e6; exit } }'
}

read -r _ exr_latlong <<< "$(median_of "${times[exr-half latlong]}")"
{
  echo "# $(date -u +%Y-%m-%d) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); median of $runs runs"
  echo
  echo "| format | layout | texels (M) | bake (s) | peak RSS (MiB) | / lat-long of the format | / lat-long EXR |$([ -n "$baseline" ] && echo " before: bake (s) | before / lat-long |")"
  echo "|---|---|---|---|---|---|---|$([ -n "$baseline" ] && echo "---|---|")"
} > "$out/layouts.md"
echo "format,layout,texels,bake_s,bake_kib,over_latlong,over_latlong_exr,before_s" > "$out/layouts.csv"
for f in exr-half hdr; do
  read -r _ latlong <<< "$(median_of "${times[$f latlong]}")"
  [ -n "$baseline" ] && read -r _ base_latlong <<< "$(median_of "${base_times[$f latlong]}")"
  for c in "${cases[@]}"; do
    read -r cf l input _ <<< "$c"
    [ "$cf" = "$f" ] || continue
    read -r kib s <<< "$(median_of "${times[$f $l]}")"
    texels=$(texels "$input")
    line="| $f | $l | $texels | $s | $((kib / 1024)) | $(ratio "$s" "$latlong") | $(ratio "$s" "$exr_latlong") |"
    bs=""
    if [ -n "$baseline" ]; then
      read -r _ bs <<< "$(median_of "${base_times[$f $l]}")"
      line="$line $bs | $(ratio "$bs" "$base_latlong") |"
    fi
    echo "$line" | tee -a "$out/layouts.md"
    echo "$f,$l,$texels,$s,$kib,$(ratio "$s" "$latlong"),$(ratio "$s" "$exr_latlong"),$bs" >> "$out/layouts.csv"
  done
done
