#!/usr/bin/env bash
# Bakes one environment in every layout and format with two builds of shprobe, under many option
# combinations, and compares every output byte for byte (results, exports, maps, previews, and the
# messages on stderr). For changes that must not change any number:
#     scripts/compare-builds.sh OLD_BUILD_DIR NEW_BUILD_DIR [WIDTH]
# OLD_BUILD_DIR and NEW_BUILD_DIR hold a `shprobe` each (e.g. a worktree of the commit before the
# change, built); NEW_BUILD_DIR also holds bench/make_layouts, which writes the inputs (lat-long
# WIDTH×WIDTH/2, default 96, and the other layouts at about as many texels). Prints one line per
# case that differs and a summary; exits 1 when any differs. IGNORE_STDERR=REGEX drops the stderr
# lines a change is known to add or alter before comparing.
set -euo pipefail
cd "$(dirname "$0")/.."
old=$(realpath "$1")/shprobe
new=$(realpath "$2")/shprobe
make_layouts=$(realpath "$2")/bench/make_layouts
width=${3:-96}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for format in exr-half exr-float hdr pfm; do
  "$make_layouts" "$work/$format" "$width" "$format"
done
"$make_layouts" "$work/grey" "$width" exr-float --grey
# A mip-mapped copy (box filter, as --max-error's MIP bound assumes) and a map with non-finite texels.
if command -v maketx >/dev/null; then
  maketx --filter box --tile 16 16 -d half "$work/exr-half/latlong.exr" -o "$work/exr-half/latlong_mip.exr" >/dev/null
  maketx --filter box --tile 16 16 -d half "$work/exr-half/vcross.exr" -o "$work/exr-half/vcross_mip.exr" >/dev/null
fi
oiiotool "$work/exr-float/latlong.exr" --pattern constant:color=nan,inf,0 4x2 3 --paste +10+5 -o "$work/exr-float/nonfinite.exr" >/dev/null

inputs=()
for d in exr-half exr-float hdr pfm grey; do
  for f in "$work/$d"/*.*; do
    case "$f" in
      *angular*) inputs+=("$f --layout angular") ;;
      *mirrorball*) inputs+=("$f --layout mirrorball") ;;
      *) inputs+=("$f") ;;
    esac
  done
  ext=$(ls "$work/$d/faces" | head -1); ext=${ext##*.}
  inputs+=("$work/$d/faces/{face}.$ext")
done

option_sets=(
  ""
  "--threads 1"
  "--threads 3"
  "--threads 5"
  "--order 4 --yaw 30 --up z --mirror-x"
  "--order 0 --no-truncation-estimate"
  "--max-error 0.05"
  "--max-error 0.3"
  "--measure-error"
  "--window sloan"
  "--window hann"
  "--lights testdata/lights_scene.json --keep 2"
  "--exposure 1.5 --scale 2"
  "--nonfinite zero"
  "--nonfinite clamp=100"
  "--input-colorspace ACEScg"
)
cube_options=("--face-rotate +X=90 --face-flip -Z=x")

cases=0 differ=0
run_case() {  # INPUT OPTIONS
  local args=($1 $2) i
  cases=$((cases + 1))
  for build in old new; do
    local bin=$old dir=$work/out-$build
    [ $build = new ] && bin=$new
    rm -rf "$dir" && mkdir -p "$dir"
    local extra=()
    case " $2 " in
      *" --measure-error "*) extra=(--irradiance-map "$dir/irr.exr" --reference "$dir/ref.exr" --error-map "$dir/err.exr" --preview "$dir/p.png") ;;
      *" --lights "*) extra=(--export glsl --export unity --export three --preview "$dir/p.png") ;;
    esac
    "$bin" bake "${args[@]}" "${extra[@]}" -o "$dir/result.json" -v >"$dir/stdout" 2>"$dir/stderr" && echo 0 >"$dir/status" ||
      echo $? >"$dir/status"
    # The seconds a bake took are the one thing that may differ.
    sed -i -E 's/, [0-9]+\.[0-9]+ s -> /, T s -> /; s/(in )[0-9]+\.[0-9]+ s$/\1T s/; s|'"$dir"'|DIR|g' "$dir/stderr"
    # Lines of stderr a change is known to add or alter (an extended regular expression).
    if [ -n "${IGNORE_STDERR:-}" ]; then grep -v -E "$IGNORE_STDERR" "$dir/stderr" >"$dir/stderr.kept" || true; mv "$dir/stderr.kept" "$dir/stderr"; fi
  done
  if ! diff -r -q "$work/out-old" "$work/out-new" >/dev/null; then
    differ=$((differ + 1))
    echo "differs: bake $1 $2"
    diff -r "$work/out-old" "$work/out-new" | head -5 | sed 's/^/    /' || true
  fi
}

for input in "${inputs[@]}"; do
  for o in "${option_sets[@]}"; do run_case "$input" "$o"; done
  case "$input" in
    *cross*|*strip*|*faces*) for o in "${cube_options[@]}"; do run_case "$input" "$o"; done ;;
  esac
done
# Batches: every single-file map of a format into one directory, several maps at once.
for d in exr-half hdr; do
  for jobs in "1 --threads 1" "2" "3 --threads 5"; do
    maps=()
    for f in "$work/$d"/*.*; do case "$f" in *angular*|*mirrorball*|*_mip*) ;; *) maps+=("$f") ;; esac; done
    cases=$((cases + 1))
    for build in old new; do
      bin=$old; [ $build = new ] && bin=$new
      rm -rf "$work/batch-$build" && mkdir -p "$work/batch-$build"
      "$bin" bake "${maps[@]}" --output-dir "$work/batch-$build/out" --jobs $jobs --order 3 --lights testdata/lights_scene.json \
        --export glsl >"$work/batch-$build/stdout" 2>"$work/batch-$build/stderr" && echo 0 >"$work/batch-$build/status" ||
        echo $? >"$work/batch-$build/status"
      # Maps baked at once report in the order they finish: the lines are compared as a set.
      sed -E 's/in [0-9]+\.[0-9]+ s$/in T s/' "$work/batch-$build/stderr" | sort >"$work/batch-$build/stderr.sorted"
      mv "$work/batch-$build/stderr.sorted" "$work/batch-$build/stderr"
    done
    if ! diff -r -q "$work/batch-old" "$work/batch-new" >/dev/null; then
      differ=$((differ + 1))
      echo "differs: batch of $d, --jobs $jobs"
      diff -r "$work/batch-old" "$work/batch-new" | head -5 | sed 's/^/    /' || true
    fi
  done
done
echo "compare-builds: $cases cases, $differ differ"
[ "$differ" -eq 0 ]
