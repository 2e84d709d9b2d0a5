#!/usr/bin/env bash
# Regenerates testdata/ on purpose (the samples, then the golden results). Review the diff.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/tests/make_testdata testdata
rm -f testdata/hostile/*.exr testdata/hostile/*.hdr testdata/hostile/*.pfm testdata/hostile/*.png testdata/hostile/*.tif testdata/hostile/lights_*.json testdata/hostile/result_*.json testdata/hostile/manifest_*.json
./build/tests/make_hostile testdata/hostile
bash scripts/update-goldens.sh
