#!/usr/bin/env bash
# Skip what a scene doesn't need: one measured figure each, written to bench/results/skip_work.md.
#   bench/skip_work.sh [RUNS]     (median of RUNS runs of the CLI, default 3; expects a Release build)
# Every figure is a wall-clock median of `shprobe` runs as a user runs it (program start included),
# taken side by side in one run of this script. Maps come from bench_bake (build/bench-maps).
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/common.sh
bench_start build/bench-skip "${1:-3}"
out=bench/results/skip_work.md
sky=$maps/sky_4096x2048_float_piz.exr
half=$maps/sky_4096x2048_half_zip.exr

mib() { awk -v b="$(stat -c %s "$1")" 'BEGIN { printf "%.1f", b / 1048576 }'; }
decoded() { "$shprobe" bake "$1" -o /dev/null -v 2>&1 | sed -n 's/.*: \([0-9.]* MiB\) of float texels decoded/\1/p' | head -1; }

{
echo "# Skip what a scene doesn't need ($(date -u +%Y-%m-%d), $(nproc) cores, median of $runs runs of the CLI)"
echo
start=$(median "$shprobe" --version)
echo "Program start (\`shprobe --version\`): $start s — part of every figure below."
echo

# 1. Channels: RGBA + 12 AOV channels (copies of the colour data under other names, so they compress
#    like it) against the RGB twin, for ZIP (the codec packs all channels of a chunk together) and
#    uncompressed scanlines.
echo "## Channels: RGBA + 12 float AOVs against the RGB-only twin (4096x2048 float)"
echo
echo "| compression | file | channels | size (MiB) | decoded by shprobe | bake (s) | bake / RGB twin |"
echo "|---|---|---|---|---|---|---|"
aovs='R,G,B,A=1.0,diffuse.R=R,diffuse.G=G,diffuse.B=B,specular.R=B,specular.G=G,specular.B=R,N.X=G,N.Y=R,N.Z=B,P.X=R,P.Y=B,Z=G'
for comp in zip none; do
  rgb=$work/rgb_$comp.exr aov=$work/aov_$comp.exr
  [ -f "$rgb" ] || oiiotool "$sky" -d float --compression "$comp" -o "$rgb"
  [ -f "$aov" ] || oiiotool "$sky" --ch "$aovs" -d float --compression "$comp" -o "$aov"
  t_rgb=$(median "$shprobe" bake "$rgb" -o /dev/null -q)
  t_aov=$(median "$shprobe" bake "$aov" -o /dev/null -q)
  echo "| $comp | RGB | 3 | $(mib "$rgb") | $(decoded "$rgb") | $t_rgb | 1.00 |"
  echo "| $comp | RGBA + 12 AOVs | 16 | $(mib "$aov") | $(decoded "$aov") | $t_aov | $(ratio "$t_aov" "$t_rgb") |"
done
echo

# 2. Lights only: no image is opened. Evidence: the result lists no source file, and the time is the
#    program start plus the lights.
./build/bench/bench_lights --write-scene "$work/lights_10k.json" 10000
echo '{"format":"shprobe.lights/1","lights":[]}' > "$work/lights_0.json"
"$shprobe" bake --lights "$work/lights_10k.json" -o "$work/lights_only.json" -q
files=$(jq '.source.files | length' "$work/lights_only.json")
layout=$(jq -r '.source.layout' "$work/lights_only.json")
t_lights=$(median "$shprobe" bake --lights "$work/lights_10k.json" -o "$work/lights_only.json" -q)
t_map=$(median "$shprobe" bake "$half" -o /dev/null -q)
t_map0=$(median "$shprobe" bake "$half" --lights "$work/lights_0.json" -o /dev/null -q)
t_map_lights=$(median "$shprobe" bake "$half" --lights "$work/lights_10k.json" -o /dev/null -q)
echo "## Lights only, and a map without --lights"
echo
echo "| bake | time (s) |"
echo "|---|---|"
echo "| lights only, 10 000 lights (result: source.layout = $layout, $files source files) | $t_lights |"
echo "| map alone (4096x2048 half ZIP) | $t_map |"
echo "| map + a lights file of 0 lights | $t_map0 |"
echo "| map + 10 000 lights | $t_map_lights |"
echo
echo "A lights-only bake opens no image: its result has $files source files, and it costs $t_lights s, the program start ($start s) plus reading, folding and writing the lights."
echo "Without --lights no lights file is read and nothing is folded: the map alone takes $t_map s, with a file of 0 lights $t_map0 s, and 10 000 lights add $(awk -v a="$t_map_lights" -v b="$t_map" 'BEGIN { printf "%.3f", a - b }') s."
echo

# 3. Maps and diagnostics computed only when asked for.
echo "## Reconstruction, reference, preview and error measurement only when asked for (4096x2048 half ZIP)"
echo
echo "| bake | time (s) | against the plain bake |"
echo "|---|---|---|"
echo "| plain bake | $t_map | 1.00 |"
for flag in "--irradiance-map $work/irr.exr" "--reference $work/ref.exr" "--preview $work/preview.png" "--measure-error"; do
  # shellcheck disable=SC2086
  t=$(median "$shprobe" bake "$half" -o /dev/null -q $flag)
  echo "| ${flag%% *} | $t | $(ratio "$t" "$t_map") |"
done
echo

# 4. A batch with --skip-unchanged: the second run hashes the maps and reads the results, no decoding.
n=8
mkdir -p "$work/batch"
small=$work/batch/map_0.exr
[ -f "$small" ] || oiiotool "$sky" --resize 2048x1024 -d half --compression zip -o "$small"
for ((i = 1; i < n; i++)); do [ -f "$work/batch/map_$i.exr" ] || cp "$small" "$work/batch/map_$i.exr"; done
rm -rf "$work/baked"
s=$(date +%s.%N)
"$shprobe" bake "$work"/batch/*.exr --output-dir "$work/baked" --skip-unchanged -q
e=$(date +%s.%N)
t_first=$(awk -v a="$s" -v b="$e" 'BEGIN { printf "%.3f", b - a }')
t_second=$(median "$shprobe" bake "$work"/batch/*.exr --output-dir "$work/baked" --skip-unchanged -q)
summary=$("$shprobe" bake "$work"/batch/*.exr --output-dir "$work/baked" --skip-unchanged 2>&1 >/dev/null | tail -1)
t_hash=$(median sha256sum "$work"/batch/*.exr)
echo "## Batch --skip-unchanged ($n maps of 2048x1024 half ZIP, $(mib "$small") MiB each)"
echo
echo "| run | time (s) |"
echo "|---|---|"
echo "| first (bakes every map) | $t_first |"
echo "| second (nothing changed) | $t_second |"
echo "| \`sha256sum\` of the $n maps | $t_hash |"
echo
echo "The second run: \`$summary\`; $(ratio "$t_second" "$t_first") of the first run, the program start and hashing the files ($t_hash s with sha256sum)."
} | tee "$out"
