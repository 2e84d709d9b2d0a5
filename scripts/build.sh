#!/usr/bin/env bash
# Configures and builds shprobe (Release) in ${BUILD_DIR:-build}, installing dependencies first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
build_dir=${BUILD_DIR:-build}
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=${BUILD_TYPE:-Release} "$@" >&2
cmake --build "$build_dir" -j"$(nproc)" >&2
