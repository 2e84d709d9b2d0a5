#!/usr/bin/env bash
# MIP levels with --max-error: a mip-mapped input is read at the coarsest level whose bound meets E.
# Writes bench/results/mip_levels.md.
#   bench/mip_levels.sh [RUNS]    (median of RUNS runs of the CLI, default 3; expects a Release build)
# The map is bench_bake's 4096x2048 float PIZ sky (a sun of radiance 5000), made into a tiled,
# box-filtered MIP pyramid with maketx; the plain file is the same map without MIP levels.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/common.sh
bench_start build/bench-mip "${1:-3}"
need maketx openimageio-tools
out=bench/results/mip_levels.md
sky=$maps/sky_4096x2048_float_piz.exr
mip=$work/sky_4096x2048_mip.exr
[ -f "$mip" ] || maketx --filter box -d float --tile 64 64 --compression zip "$sky" -o "$mip" >/dev/null

# MiB of float texels shprobe decoded (its -v notes, summed over every level it read)
decoded() {
  "$shprobe" bake "$@" -o /dev/null -v 2>&1 | sed -n 's/.*: \([0-9.]*\) MiB of float texels decoded/\1/p' |
    awk '{ s += $1 } END { printf "%.1f MiB", s }'
}
# strategy, projected size and bound from the result's max_error block
chosen() {
  "$shprobe" bake "$@" -o "$work/result.json" -q
  jq -r '.max_error | "\(.strategy)\(if .mip_level then " level \(.mip_level)" elif .factor > 1 then " x\(.factor)" else "" end) | \(.projected.width)x\(.projected.height) | \(.bound)"' "$work/result.json"
}

{
echo "# MIP levels with --max-error ($(date -u +%Y-%m-%d), $(nproc) cores, median of $runs runs of the CLI)"
echo
echo "4096x2048 float sky with a sun; \`maketx --filter box -d float --tile 64 64\` for the mip-mapped file."
echo
echo "| file | --max-error | chosen | projected | bound | float texels decoded | bake (s) | against the full bake |"
echo "|---|---|---|---|---|---|---|---|"
t_full=$(median "$shprobe" bake "$mip" -o /dev/null -q)
echo "| mip-mapped | – | full | 4096x2048 | 0 | $(decoded "$mip") | $t_full | 1.00 |"
for e in 0.5 0.2 0.05; do
  t=$(median "$shprobe" bake "$mip" --max-error "$e" -o /dev/null -q)
  echo "| mip-mapped | $e | $(chosen "$mip" --max-error "$e") | $(decoded "$mip" --max-error "$e") | $t | $(ratio "$t" "$t_full") |"
done
t_plain=$(median "$shprobe" bake "$sky" -o /dev/null -q)
echo "| plain (PIZ, no MIP levels) | – | full | 4096x2048 | 0 | $(decoded "$sky") | $t_plain | 1.00 |"
for e in 0.5 0.2; do
  t=$(median "$shprobe" bake "$sky" --max-error "$e" -o /dev/null -q)
  echo "| plain (PIZ, no MIP levels) | $e | $(chosen "$sky" --max-error "$e") | $(decoded "$sky" --max-error "$e") | $t | $(ratio "$t" "$t_plain") |"
done
echo
echo "The decoded column is shprobe's own count (its -v notes), summed over every level it read: with a MIP level chosen, the levels tried (coarsest first) and the level used, never the full map."
} | tee "$out"
