#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/) with Clang and the sanitizers in build-fuzz/ and runs each
# for SECONDS_PER_TARGET (default 30) through CTest's `fuzz` label. scripts/test.sh runs it; for a long run:
#   SECONDS_PER_TARGET=600 bash scripts/fuzz.sh
#   build-fuzz/fuzz/geojson_fuzz -max_total_time=3600 build-fuzz/fuzz/corpus/geojson fuzz/seeds/geojson
# A finding leaves the input that caused it in build-fuzz/fuzz/findings/ (crash-, timeout-, oom-).
#   FUZZ_BUILD_DIR  build folder (default: build-fuzz)
#   JOBS            parallel build and fuzz jobs (default: nproc)
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=${FUZZ_BUILD_DIR:-build-fuzz}
jobs=${JOBS:-$(nproc)}
seconds=${SECONDS_PER_TARGET:-30}

cmake --preset fuzz -B "$build_dir" -DMICROVOL_FUZZ_SECONDS="$seconds"  # CMakePresets.json
cmake --build "$build_dir" -j "$jobs"
ctest --test-dir "$build_dir" -L fuzz --output-on-failure -j "$jobs"
