# Shared by the bench/*.sh scripts (sourced from the repository's root).

# need COMMAND PACKAGE: installs the Debian package when the command is missing
need() { command -v "$1" >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y -q "$2" >&2; }; }

# bench_start WORK RUNS: the scripts' common start. Sets `runs`, `shprobe` (the Release CLI), `maps`
# (bench_bake's maps, ${BENCH_MAPS:-build/bench-maps}, made if missing) and `work`; needs jq.
bench_start() {
  work=$1
  runs=$2
  shprobe=./build/shprobe
  maps=${BENCH_MAPS:-build/bench-maps}
  need jq jq
  mkdir -p "$maps" "$work" bench/results
  ./build/bench/bench_bake --dir "$maps" --generate
}

# median SECONDS of `runs` runs of a command (stdout and stderr dropped; a failure stops the script)
median() {
  local times=() i s e
  for ((i = 0; i < runs; i++)); do
    s=$(date +%s.%N)
    "$@" >/dev/null 2>&1 || { echo "$(basename "$0"): failed: $*" >&2; exit 1; }
    e=$(date +%s.%N)
    times+=("$(awk -v a="$s" -v b="$e" 'BEGIN { printf "%.3f", b - a }')")
  done
  printf '%s\n' "${times[@]}" | sort -g | sed -n "$(((runs + 1) / 2))p"
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", a / b }'; }
