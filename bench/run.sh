#!/usr/bin/env bash
# Runs the Google Benchmark suites and, in the same run on the same inputs, the peer scripts;
# prints a Markdown table (microvol vs peer, ratio) for bench/README.md.
#   BUILD_DIR (default build), RESULTS (default bench/results)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
results=${RESULTS:-bench/results}
mkdir -p "$results"

cmake --build "$build_dir" -j "$(nproc)" --target microvol_bench_stages microvol-synth >/dev/null

# Identical inputs for both sides: the synthetic sections the C++ benchmark generates (seed 1).
synth_dir="$results/inputs"
rm -rf "$synth_dir"
t16=$("$build_dir/tests/microvol-synth" -o "$synth_dir/mono16" --width 1280 --height 1024 \
  --format Mono16 --nuclei 436 | awk '{print $2}')
trgb=$("$build_dir/tests/microvol-synth" -o "$synth_dir/rgb8" --width 640 --height 480 \
  --format RGB8 --nuclei 102 | awk '{print $2}')

"$build_dir/bench/microvol_bench_stages" --benchmark_format=json \
  --benchmark_out="$results/stages.json" --benchmark_out_format=json \
  --benchmark_min_time=0.5 >/dev/null
/usr/bin/python3 bench/peers/opencv_peer.py \
  "Mono16_1280x1024=$synth_dir/mono16/section_000.png" "$t16" \
  "RGB8_640x480=$synth_dir/rgb8/section_000.png" "$trgb" > "$results/opencv_peer.json"

/usr/bin/python3 - "$results/stages.json" "$results/opencv_peer.json" <<'PY'
import json, sys
ours = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
peer = json.load(open(sys.argv[2]))
print("| operation | shape | microvol ms | python3-opencv ms | speed-up |")
print("|---|---|---:|---:|---:|")
for key, seconds in peer.items():
    op, shape = key.split("/")
    b = ours.get(f"BM_{op}/{shape}")
    if b is None:
        continue
    ms = b["real_time"] * {"ns": 1e-6, "us": 1e-3, "ms": 1.0}[b["time_unit"]]
    print(f"| {op} | {shape} | {ms:.2f} | {seconds * 1e3:.2f} | {seconds * 1e3 / ms:.2f}x |")
print()
print("| whole chain, slices in parallel | threads | slices/s |")
print("|---|---:|---:|")
for name, b in ours.items():
    if name.startswith("BM_ChainThroughput"):
        _, shape, threads, _ = name.split("/")
        print(f"| {shape} | {threads} | {b['slices/s']:.0f} |")
PY
