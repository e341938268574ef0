#!/usr/bin/env bash
# The README's test command: installs what is missing (apt), checks formatting, builds, and runs
# every test with CTest, then builds the fuzz targets (Clang, sanitizers) and runs each for 30 s
# (scripts/fuzz.sh). Exits non-zero on any failure.
#   BUILD_DIR  build folder (default: build)
#   JOBS       parallel build and test jobs (default: nproc)
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}

bash scripts/setup.sh
bash scripts/check-format.sh
cmake --preset ci -B "$build_dir"  # CMakePresets.json
cmake --build "$build_dir" -j "$jobs"
ctest --test-dir "$build_dir" --output-on-failure -j "$jobs"
bash scripts/fuzz.sh
