#!/usr/bin/env bash
# Command 1 of the README: set up, build, and bake the bundled sample map into sample_sky.json.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/shprobe bake testdata/sample_sky.exr -o sample_sky.json -v
echo "wrote sample_sky.json; its irradiance coefficients (r, g, b for L00, L1-1, L10, L11, L2-2 ... L22):"
python3 -c 'import json; [print(" ", c) for c in json.load(open("sample_sky.json"))["irradiance"]]' 2>/dev/null ||
  grep -A 11 '"irradiance"' sample_sky.json
