#!/usr/bin/env bash
# Regenerates testdata/ on purpose (the samples, then the golden results). Review the diff.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/tests/make_testdata testdata
bash scripts/update-goldens.sh
