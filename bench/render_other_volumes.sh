#!/usr/bin/env bash
# The renderer against VTK's fixed-point ray caster on volumes it was not tuned on (the render
# benchmark's two volumes are one generator's): the bundled DeepSlice series (real sections,
# built by `microvol build`) and two synthetic volumes of other seeds, shapes and section
# thicknesses. Each at the favourable settings (BM_Render's) and at the defaults (the fitted
# classifier), three pairs (microvol, then VTK on every volume) one after the other; prints a
# Markdown table for bench/README.md. Run by bench/run.sh; alone: bash bench/render_other_volumes.sh
#   BUILD_DIR (default build), RESULTS (default bench/results)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
results=${RESULTS:-bench/results}/other-volumes
mkdir -p "$results"
if ! /usr/bin/python3 -c 'import vtk' 2>/dev/null || ! command -v xvfb-run >/dev/null; then
  echo "(python3-vtk9 or xvfb missing: apt-get install python3-vtk9 xvfb for the render peer)" >&2
  exit 0
fi
cmake --build "$build_dir" -j "$(nproc)" --target microvol microvol_bench_render \
  microvol-synth-volume >/dev/null

microvol="$build_dir/daemon/cli/microvol"
# The demo's assumptions for the DeepSlice sections (scripts/demo.sh): 4 µm pixels, 50 µm.
sections=(tests/data/deepslice-glta/sections-50pc/*.png)  # in name order: the series' order
"$microvol" build "${sections[@]}" --thickness 50 --pixel-size 4 \
  -o "$results/deepslice-35.ome.tif" >/dev/null 2>&1
"$build_dir/tests/microvol-synth-volume" -o "$results/synth-800x600x96.ome.tif" --width 800 \
  --height 600 --depth 96 --thickness 3 --nuclei 160 --seed 2
"$build_dir/tests/microvol-synth-volume" -o "$results/synth-1024x768x24.ome.tif" --width 1024 \
  --height 768 --depth 24 --thickness 10 --nuclei 500 --seed 3
volumes=(deepslice-35 synth-800x600x96 synth-1024x768x24)

# shellcheck source=bench/vtk_render_pair.sh
source bench/vtk_render_pair.sh
paths=""
for v in "${volumes[@]}"; do paths+="$results/$v.ome.tif:"; done
pairs=3
for pair in $(seq 1 $pairs); do
  MICROVOL_BENCH_VOLUMES=$paths "$build_dir/bench/microvol_bench_render" \
    --benchmark_filter=BM_RenderFile --benchmark_out="$results/render-$pair.json" \
    --benchmark_out_format=json >/dev/null 2>&1
  for v in "${volumes[@]}"; do
    vtk_render_pair "$results/$v.ome.tif" "$results/vtk-$v-favourable-$pair.json" \
      "$results/vtk-$v-defaults-$pair.json"
  done
done
/usr/bin/python3 - "$results" $pairs "${volumes[@]}" <<'PY'
import json, statistics, sys
results, pairs, volumes = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
ours = [{b["name"].removesuffix("/real_time"): b["real_time"] for b in json.load(open(f"{results}/render-{i}.json"))["benchmarks"]}
        for i in range(1, pairs + 1)]
print()
print(f"| render 512x512, shading on, step 1 voxel, 2 threads ({pairs} pairs) | microvol ms | VTK fixed-point ms | VTK / microvol, median of pairs | fastest / fastest |")
print("|---|---:|---:|---:|---:|")
worst = None
for settings in ("favourable", "defaults"):
    for v in volumes:
        mine = [run[f"BM_RenderFile/{v}/{settings}"] for run in ours]
        vtk = [json.load(open(f"{results}/vtk-{v}-{settings}-{i}.json"))["median_ms"]
               for i in range(1, pairs + 1)]
        ratios = [a / b for a, b in zip(vtk, mine)]
        worst = min(ratios) if worst is None else min(worst, min(ratios))
        print(f"| {v}, {settings} | {statistics.median(mine):.0f} | {statistics.median(vtk):.0f} |"
              f" {statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) |"
              f" {min(vtk) / min(mine):.2f}x |")
print(f"\nworst pair: {worst:.2f}x")
PY
