#!/usr/bin/env bash
# Peak memory and wall time of the CLI on large JSON inputs, under /usr/bin/time (%e, %M):
#   lights 250k   a valid lights-only bake of 250 000 lights (16 MiB of JSON, bench_lights' scene)
#   lights 1M     the same of 1 000 000 lights (64 MiB, the largest lights file accepted)
#   lights bomb   a 64 MiB lights file whose unknown key holds [{}, {}, …]: refused (exit 3)
#   result bomb   `compare` of a result with a 60 MiB unknown key of [{}, …] (read, not built)
# Writes bench/results/json_memory.md.
#   bench/json_memory.sh                                      # after scripts/build.sh
#   SHPROBE_BASELINE=/path/to/old/shprobe bench/json_memory.sh  # adds that binary's figures ("before")
# Inputs are generated into build/bench-skip/json_memory (never committed). About a minute on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SHPROBE:-build/shprobe}
baseline=${SHPROBE_BASELINE:-}
work=build/bench-skip/json_memory
out=bench/results
mkdir -p "$work" "$out"
command -v /usr/bin/time >/dev/null || { export DEBIAN_FRONTEND=noninteractive; apt-get install -y -q time >&2; }

[ -f "$work/lights_250k.json" ] || build/bench/bench_lights --write-scene "$work/lights_250k.json" 250000
[ -f "$work/lights_1m.json" ] || build/bench/bench_lights --write-scene "$work/lights_1m.json" 1000000
[ -f "$work/lights_bomb.json" ] || python3 - "$work/lights_bomb.json" <<'EOF'
import sys
n = (64 << 20) // 3 - 40
with open(sys.argv[1], "w") as f:
    f.write('{"format": "shprobe.lights/1", "lights": [], "extra": [' + ",".join(["{}"] * n) + "]}")
EOF
if [ ! -f "$work/result_bomb.json" ]; then
  "$bin" bake --lights testdata/lights_scene.json --keep 2 -o "$work/small.json" -q
  python3 - "$work/small.json" "$work/result_bomb.json" <<'EOF'
import sys
text = open(sys.argv[1]).read()
n = (60 << 20) // 3
open(sys.argv[2], "w").write("{\n  \"later\": [" + ",".join(["{}"] * n) + "]," + text[1:])
EOF
  rm -f "$work/small.json"
fi

# run LABEL BINARY ARGS…: "| wall | peak RSS | exit |" of one run
run() {
  local b=$2
  shift 2
  local code=0
  /usr/bin/time -f "%e %M" -o "$work/time" "$b" "$@" >/dev/null 2>&1 || code=$?
  read -r secs kib < <(tail -n 1 "$work/time")
  echo "$secs | $((kib / 1024)) | $code"
}

cases=("lights 250k (16 MiB)|bake --lights $work/lights_250k.json -o $work/out.json -q"
       "lights 1M (64 MiB)|bake --lights $work/lights_1m.json -o $work/out.json -q"
       "lights bomb (64 MiB unknown key)|bake --lights $work/lights_bomb.json -o $work/out.json -q"
       "result bomb (60 MiB unknown key)|compare $work/result_bomb.json $work/result_bomb.json")
{
  if [ -n "$baseline" ]; then
    echo "| case | before: wall (s) | peak RSS (MiB) | exit | after: wall (s) | peak RSS (MiB) | exit |"
    echo "|---|---|---|---|---|---|---|"
  else
    echo "| case | wall (s) | peak RSS (MiB) | exit |"
    echo "|---|---|---|---|"
  fi
  for c in "${cases[@]}"; do
    label=${c%%|*}
    read -r -a args <<< "${c#*|}"
    if [ -n "$baseline" ]; then
      echo "| $label | $(run "$label" "$baseline" "${args[@]}") | $(run "$label" "$bin" "${args[@]}") |"
    else
      echo "| $label | $(run "$label" "$bin" "${args[@]}") |"
    fi
  done
} | tee "$out/json_memory.md"
