#!/usr/bin/env bash
# Runs the Google Benchmark suites and, in the same run on the same inputs, the peer scripts;
# prints a Markdown table (microvol vs peer, ratio) for bench/README.md.
#   BUILD_DIR (default build), RESULTS (default bench/results)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
results=${RESULTS:-bench/results}
mkdir -p "$results"

cmake --build "$build_dir" -j "$(nproc)" --target microvol_bench_stages microvol_bench_registration \
  microvol_bench_render microvol_bench_daemon microvol_bench_export microvol_bench_live microvol_bench_batch microvol-synth \
  microvol-synth-volume >/dev/null

# Identical inputs for both sides: the synthetic sections the C++ benchmark generates (seed 1).
synth_dir="$results/inputs"
rm -rf "$synth_dir"
t16=$("$build_dir/tests/microvol-synth" -o "$synth_dir/mono16" --width 1280 --height 1024 \
  --format Mono16 --nuclei 436 | awk '{print $2}')
trgb=$("$build_dir/tests/microvol-synth" -o "$synth_dir/rgb8" --width 640 --height 480 \
  --format RGB8 --nuclei 102 | awk '{print $2}')

"$build_dir/bench/microvol_bench_stages" --benchmark_format=json \
  --benchmark_out="$results/stages.json" --benchmark_out_format=json \
  --benchmark_min_time=0.5 >/dev/null 2>&1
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

# Registration: microvol on the ANHIR pairs and at the series shapes, elastix on the same pairs.
"$build_dir/bench/microvol_bench_registration" --benchmark_out="$results/registration.json" \
  --benchmark_out_format=json >/dev/null 2>&1
anhir=tests/data/anhir-lung-lesion-3
elastix_rows=""
if command -v elastix >/dev/null; then
  for params in bench/peers/elastix-affine.txt bench/peers/elastix-affine-long.txt; do
    name=$(basename "$params" .txt)
    /usr/bin/python3 bench/peers/elastix_peer.py "$anhir" "$results/elastix-work" "$params" 2 \
      > "$results/$name.json"
    elastix_rows="$elastix_rows $results/$name.json"
  done
  /usr/bin/python3 bench/peers/elastix_peer.py "$anhir" "$results/elastix-work" \
    bench/peers/elastix-affine.txt 2 bench/peers/elastix-bspline.txt > "$results/elastix-bspline.json"
  elastix_rows="$elastix_rows $results/elastix-bspline.json"
else
  echo "(elastix not installed: apt-get install elastix for the registration peer)" >&2
fi
/usr/bin/python3 bench/peers/landmark_floor.py "$anhir" > "$results/landmark_floor.json"
/usr/bin/python3 - "$results/registration.json" "$results/landmark_floor.json" $elastix_rows <<'PY'
import json, os, sys
ours = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
floor = json.load(open(sys.argv[2]))
affine = ours["BM_RegisterAnhir/0/real_time"]
elastic = ours["BM_RegisterAnhir/1/real_time"]
print()
print("| registration (20 ordered ANHIR lung-lesion-3 pairs, 5 % images) | mean TRE px | mean rTRE | worst rTRE | mean median rTRE | time per pair |")
print("|---|---:|---:|---:|---:|---:|")
print(f"| before registration (identity) | {affine['TRE_before_px']:.2f} | | | | |")
for name, b in (("microvol affine", affine), ("microvol elastic", elastic)):
    print(f"| {name} | {b['TRE_px']:.2f} | {b['rTRE_pct']:.2f} % | {b['rTRE_worst_pct']:.2f} % | "
          f"{b['rTRE_median_pct']:.2f} % | {b['ms_per_pair']:.1f} ms |")
for path in sys.argv[3:]:
    peer = json.load(open(path))
    print(f"| elastix, {os.path.basename(path)[:-5]} | {peer['mean_tre_px']:.2f} | "
          f"{peer['mean_tre_pct']:.2f} % | {peer['worst_tre_pct']:.2f} % | | "
          f"{peer['mean_seconds']*1e3:.0f} ms |")
print(f"| landmarks only: best affine (least squares) | {floor['best_affine_tre_px']:.2f} | "
      f"{floor['best_affine_rtre_pct']:.2f} % | | | |")
print(f"| landmarks only: leave-one-out thin-plate spline | {floor['loo_tps_tre_px']:.2f} | "
      f"{floor['loo_tps_rtre_pct']:.2f} % | {floor['loo_tps_worst_rtre_pct']:.2f} % | | |")
print()
print("| microvol registration of one pair | time |")
print("|---|---:|")
for name, b in ours.items():
    if name.startswith("BM_RegisterPair"):
        _, w, h, elastic_on, _ = name.split("/")
        model = "affine + elastic" if elastic_on == "1" else "affine"
        print(f"| {w}x{h}, {model} | {b['real_time']:.1f} ms |")
    if name.startswith("BM_RefineElastic"):
        print(f"| 1280x1024, elastic refinement alone | {b['real_time']:.1f} ms |")
PY

# Rendering: microvol and VTK's fixed-point ray caster on the same synthetic volumes. The machine
# is noisy, so three pairs (microvol, then VTK on both shapes) run one after the other; the table
# gives the medians, the median of the pairs' ratios and the ratio of the fastest times.
pairs=3
have_vtk=0
if /usr/bin/python3 -c 'import vtk' 2>/dev/null && command -v xvfb-run >/dev/null; then
  have_vtk=1
  for shape in 1280x1024 640x480; do
    w=${shape%x*}; h=${shape#*x}
    "$build_dir/tests/microvol-synth-volume" -o "$results/inputs/volume-$shape.ome.tif" --width "$w" \
      --height "$h" --depth 44 --pixel-size 0.5 --thickness 5 --nuclei $((w * h / 3000))
  done
else
  echo "(python3-vtk9 or xvfb missing: apt-get install python3-vtk9 xvfb for the render peer)" >&2
fi
# At the defaults too (BM_RenderAsUsers), VTK given the classifier microvol fits.
# shellcheck source=bench/vtk_render_pair.sh
source bench/vtk_render_pair.sh
for pair in $(seq 1 $pairs); do
  "$build_dir/bench/microvol_bench_render" --benchmark_out="$results/render-$pair.json" \
    --benchmark_out_format=json >/dev/null 2>&1
  if [ $have_vtk = 1 ]; then
    for shape in 1280x1024 640x480; do
      vtk_render_pair "$results/inputs/volume-$shape.ome.tif" "$results/vtk-$shape-$pair.json" \
        "$results/vtk-defaults-$shape-$pair.json"
    done
  fi
done
/usr/bin/python3 - "$results" $pairs $have_vtk <<'PY'
import json, statistics, sys
results, pairs, have_vtk = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
ours = [{b["name"]: b["real_time"] for b in json.load(open(f"{results}/render-{i}.json"))["benchmarks"]}
        for i in range(1, pairs + 1)]
print()
print(f"| render 512x512, shading on, step 1 voxel, 2 threads ({pairs} pairs) | microvol ms | VTK fixed-point ms | VTK / microvol, median of pairs | fastest / fastest |")
print("|---|---:|---:|---:|---:|")
def rows(prefix, peer):
    for name in ours[0]:
        parts = name.split("/")
        if parts[0] != prefix or (prefix == "BM_RenderAsUsers" and parts[3] == "1"):
            continue  # the previews have a table of their own
        shape = f"{parts[1]}x{parts[2]}"
        mine = [run[name] for run in ours]
        line = f"| {shape}x44 8-bit | {statistics.median(mine):.0f} |"
        if have_vtk:
            vtk = [json.load(open(f"{results}/{peer}{shape}-{i}.json"))["median_ms"] for i in range(1, pairs + 1)]
            ratios = [v / m for v, m in zip(vtk, mine)]
            line += (f" {statistics.median(vtk):.0f} | {statistics.median(ratios):.2f}x"
                     f" ({min(ratios):.2f}-{max(ratios):.2f}) | {min(vtk) / min(mine):.2f}x |")
        else:
            line += " | | |"
        print(line)
rows("BM_Render", "vtk-")
print()
print(f"| render 512x512 at the defaults (fitted density classifier, shading on, step 1, all cores; {pairs} pairs) | microvol ms | VTK fixed-point ms | VTK / microvol, median of pairs | fastest / fastest |")
print("|---|---:|---:|---:|---:|")
rows("BM_RenderAsUsers", "vtk-defaults-")
print()
print("| interactive preview at the defaults (512x512 shown, half resolution, double step) | microvol ms | frames/s |")
print("|---|---:|---:|")
for name in ours[0]:
    parts = name.split("/")
    if parts[0] == "BM_RenderAsUsers" and parts[3] == "1":
        ms = statistics.median(run[name] for run in ours)
        print(f"| {parts[1]}x{parts[2]}x44 8-bit | {ms:.1f} | {1000 / ms:.0f} |")
PY

# The same comparison on volumes the renderer was not tuned on (real sections, other shapes).
BUILD_DIR="$build_dir" RESULTS="$results" bash bench/render_other_volumes.sh

# The daemon end to end: ingest through a replay camera, render latency under 1/4/16 clients.
"$build_dir/bench/microvol_bench_daemon" --benchmark_out="$results/daemon.json" \
  --benchmark_out_format=json >/dev/null 2>&1
/usr/bin/python3 - "$results/daemon.json" <<'PY'
import json, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
print()
print("| microvold | clients | result |")
print("|---|---:|---:|")
for b in runs:
    if b["name"].startswith("BM_Ingest"):
        print(f"| ingest: 35 sections 512x335 RGB, capture -> stored -> processed -> registered -> volume | 1 | {b['slices/s']:.1f} slices/s |")
for b in runs:
    if b["name"].startswith("BM_RenderLatency"):
        threads = b["threads"]
        latency = b["latency_ms"]
        print(f"| render 512x512 Drebin, mean latency per client | {threads} | {latency:.0f} ms ({threads * 1000 / latency:.1f} renders/s) |")
for b in runs:
    if b["name"].startswith("BM_Restart/"):
        reuse = "stored registrations reused" if "reuse:1" in b["name"] else "registrations deleted first"
        print(f"| restart until the volume is served, 35 sections ({reuse}) | 1 | {b['real_time']:.0f} ms |")
for b in runs:
    if b["name"].startswith("BM_RestartDeep/"):
        sections = b["name"].split("sections:")[1].split("/")[0]
        print(f"| restart until the volume is served, {sections} sections 1280x1024 (registrations reused) "
              f"| 1 | {b['real_time']:.0f} ms ({b['per_section_ms']:.1f} ms a section) |")
PY

# The live volume at depth: one more 1280x1024 section at 100, 1,000 and 5,000 sections (2 GiB budget).
"$build_dir/bench/microvol_bench_live" --benchmark_out="$results/live.json" \
  --benchmark_out_format=json >/dev/null 2>&1
/usr/bin/python3 - "$results/live.json" <<'PY'
import json, sys
runs = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
print()
depths = (100, 1000, 5000)
print("| one more section, 1280x1024 | " + " | ".join(f"at {d:,} sections" for d in depths) + " |")
print("|---|" + "---:|" * len(depths))
def row(label, name, field, scale=1.0, unit="ms"):
    cells = []
    for depth in depths:
        b = next(v for k, v in runs.items() if k.startswith(f"{name}/sections:{depth}/"))
        value = b[field] * scale
        cells.append((f"{value:.0f}" if value >= 100 else f"{value:.3g}") + f" {unit}".rstrip())
    print(f"| {label} | " + " | ".join(cells) + " |")
row("resolution level held (budget 2 GiB)", "BM_PublishSlice", "level", unit="")
row("publish the new version", "BM_PublishSlice", "real_time")
row("its renderer's preparation", "BM_PublishSlice", "prepare_ms")
row("first 512x512 render of the new version", "BM_FirstRenderAfterSlice", "real_time")
row("the stack prepared whole and rendered", "BM_FirstRenderAfterSlice", "whole_ms")
row("the volume's voxels", "BM_PublishSlice", "volume_mb", unit="MB")
row("resident memory once built, published and rendered", "BM_PublishSlice", "rss_mb", unit="MB")
PY

# Exports: OME-Zarr throughput and live append cost (microvol), python3-zarr writing the same
# volume (one level, no fsync), and the surface mesh.
"$build_dir/bench/microvol_bench_export" --benchmark_out="$results/export.json" \
  --benchmark_out_format=json >/dev/null 2>&1
zarr_rows=""
if /usr/bin/python3 -c 'import zarr, numcodecs, tifffile' 2>/dev/null; then
  for shape in 1280x1024 640x480; do
    w=${shape%x*}; h=${shape#*x}
    volume="$results/inputs/volume-$shape.ome.tif"
    [ -f "$volume" ] || "$build_dir/tests/microvol-synth-volume" -o "$volume" --width "$w" \
      --height "$h" --depth 44 --pixel-size 0.5 --thickness 5 --nuclei $((w * h / 3000))
    store="$results/inputs/volume-$shape.ome.zarr"
    [ -d "$store" ] || "$build_dir/daemon/cli/microvol" export "$volume" -o "$store" >/dev/null
    /usr/bin/python3 bench/peers/zarr_peer.py "$volume" "$results/peer.zarr" --read "$store" \
      > "$results/zarr-$shape.json"
    zarr_rows="$zarr_rows $shape=$results/zarr-$shape.json"
  done
fi
/usr/bin/python3 - "$results/export.json" $zarr_rows <<'PY'
import json, sys
runs = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
peers = dict(arg.split("=", 1) for arg in sys.argv[2:])
print()
print("| OME-Zarr, 8-bit x44 | microvol MB/s (pyramid, durable) | python3-zarr MB/s (one level, no fsync) | append one slice, all levels | read level 0: microvol MB/s | python3-zarr MB/s |")
print("|---|---:|---:|---:|---:|---:|")
for shape in ["1280x1024", "640x480"]:
    w, h = shape.split("x")
    whole = runs[f"BM_OmeZarrExport/{w}/{h}/real_time"]
    append = runs[f"BM_OmeZarrAppendSlice/{w}/{h}/iterations:44/real_time"]
    read = runs[f"BM_OmeZarrReadLevel/{w}/{h}/0/0/real_time"]
    peer = json.load(open(peers[shape])) if shape in peers else {}
    fmt = lambda key: f"{peer[key]:.0f}" if key in peer else ""
    print(f"| {shape} | {whole['bytes_per_second'] / 1e6:.0f} | {fmt('mb_per_s')} | {append['real_time']:.1f} ms | {read['bytes_per_second'] / 1e6:.0f} | {fmt('read_mb_per_s')} |")
half = runs.get("BM_OmeZarrReadLevel/1280/1024/1/0/real_time")
noise = runs.get("BM_OmeZarrReadLevel/1280/1024/0/1/real_time")
if half and noise:
    print()
    print(f"Reading level 1 of the 1280x1024x44 store (640x512x44): {half['real_time']:.1f} ms; level 0 "
          f"of the same volume filled with noise (incompressible, the worst case): "
          f"{noise['bytes_per_second'] / 1e6:.0f} MB/s.")
mesh = runs.get("BM_SurfaceMesh/640/480")
if mesh:
    print()
    print(f"Surface mesh of the 640x480x44 volume at gray 200: {mesh['real_time']:.0f} ms, {mesh['Mtriangles']:.2f} M triangles.")
PY

# Batch reconstruction against the single-process build: here, and on a one-node Slurm the
# benchmark starts (root; skipped otherwise). Tens of minutes: 200 sections of 2048² and 8 of
# 8192² are generated and built each way.
"$build_dir/bench/microvol_bench_batch" --benchmark_out="$results/batch.json" \
  --benchmark_out_format=json >/dev/null 2>&1
/usr/bin/python3 - "$results/batch.json" <<'PY'
import json, sys
runs = {b["name"].split("/iterations")[0]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
print()
print("| series | build | batch here | batch on Slurm | build peak | batch here peak | Slurm tasks' peak: chain / pairs / stack |")
print("|---|---:|---:|---:|---:|---:|---:|")
for sections, side in ((12, 2048), (48, 2048), (200, 2048), (8, 8192)):
    key = f"sections:{sections}/side:{side}"
    build, here = runs[f"BM_Build/{key}"], runs[f"BM_BatchHere/{key}"]
    slurm = runs.get(f"BM_BatchSlurm/{key}")
    ratio = lambda b: f"{b['real_time']:.1f} s ({b['real_time'] / build['real_time']:.1f}x)"
    tasks = " / ".join(f"{slurm[k + '_task_rss_mb']:.0f}" for k in ("chain", "pairs", "stack")) + " MB" if slurm and "chain_task_rss_mb" in slurm else "skipped"
    print(f"| {sections} x {side}² | {build['real_time']:.1f} s | {ratio(here)} | {ratio(slurm) if slurm and 'chain_task_rss_mb' in slurm else 'skipped'} "
          f"| {build['peak_rss_mb']:.0f} MB | {here['peak_rss_mb']:.0f} MB | {tasks} |")
split = [runs.get(f"BM_BatchSlurmCpusPerTask/sections:48/side:2048/cpus_per_task:{n}") for n in (1, 2)]
if all(b and "chain_task_rss_mb" in b for b in split):
    print()
    print("| 48 x 2048² on the one node (2 CPUs) | wall time |")
    print("|---|---:|")
    print(f"| two tasks at once, one CPU each (--cpus-per-task=1) | {split[0]['real_time']:.1f} s |")
    print(f"| one task at a time, two threads (--cpus-per-task=2) | {split[1]['real_time']:.1f} s ({split[1]['real_time'] / split[0]['real_time']:.2f}x) |")
PY
