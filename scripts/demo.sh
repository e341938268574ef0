#!/usr/bin/env bash
# The README's main job, offline for now: sets up and builds microvol, runs the 2D slice pipeline
# over the bundled sample series and a real IHC section, builds the series into a registered
# volume (OME-TIFF) and renders it from several angles with each classifier, writing everything
# to out/. The daemon issue turns this into the full daemon run (capture -> process -> render ->
# export over gRPC).
#   BUILD_DIR  build folder (default: build)    OUT_DIR  results (default: out)
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=${BUILD_DIR:-build}
out_dir=${OUT_DIR:-out}

bash scripts/setup.sh
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j "$(nproc)" --target microvol
microvol="$build_dir/daemon/cli/microvol"

rm -rf "$out_dir"
mkdir -p "$out_dir/ihc" "$out_dir/volume" "$out_dir/renders"

# 1. The sample series (35 DAB-stained mouse-brain sections), in section order (the sNNN number
#    in each name; one file carries another series prefix, so plain name order would misplace it).
series_dir=tests/data/deepslice-glta/sections-50pc
mapfile -t slices < <(for f in "$series_dir"/*.png; do
  n=${f##*_s}; echo "${n%.png} $f"; done | sort -n | cut -d' ' -f2)
echo "demo: processing ${#slices[@]} sections of the sample series"
# Densely stained tissue is dark after the contrast stretch: threshold 60 marks it.
"$microvol" process "${slices[@]}" -o "$out_dir/series" --median 3 --contrast stretch \
  --threshold 60 --disk-diameter 3 --min-size 20 --previews

# 2. A real IHC section with hematoxylin nuclei: segmentation with mask and preview.
echo "demo: segmenting nuclei in tests/data/ihc-colon/ihc.png"
"$microvol" segment tests/data/ihc-colon/ihc.png -o "$out_dir/ihc/merged.png" --median 3 \
  --channel hematoxylin --threshold 170 --disk-diameter 3 --min-size 20 --mask-out "$out_dir/ihc/mask.png" \
  --preview-out "$out_dir/ihc/preview.png" --slice-index 1

# 3. Tissue zones from QuPath-style outlines (GeoJSON), compressed into gray ranges.
echo "demo: mapping tissue zones of the IHC section"
"$microvol" zones tests/data/ihc-colon/ihc.png --geojson config/examples/zones-ihc.geojson \
  --table config/examples/zones-tissues.json -o "$out_dir/ihc/zoned.png" \
  --labels-out "$out_dir/ihc/zone-labels.png"

# 4. The series as a volume: 2D chain, registration of every section to its neighbour, stacking.
#    The sections are every 5th of a series; pixel size and thickness are stated assumptions
#    (tests/data/deepslice-glta/SOURCE.txt): 4 µm pixels at this 50 % size, 5 x 10 µm apart.
echo "demo: building the registered volume"
"$microvol" build "${slices[@]}" --thickness 50 --pixel-size 4 --median 3 --register affine \
  -o "$out_dir/volume/series.ome.tif" --transforms-out "$out_dir/volume/transforms.json"

# 5. Renders: the three classifiers, shaded, from a few angles.
echo "demo: rendering"
render() { "$microvol" render "$out_dir/volume/series.ome.tif" --width 512 --height 512 "$@"; }
render -o "$out_dir/renders/drebin-az30-el30.png" --classifier drebin --azimuth 30 --elevation 30
render -o "$out_dir/renders/drebin-az120-el20.png" --classifier drebin --azimuth 120 --elevation 20
render -o "$out_dir/renders/levoy-az30-el30.png" --classifier levoy --iso 150 --azimuth 30 --elevation 30
render -o "$out_dir/renders/density-az30-el30.png" --classifier density --l-inf 60 --l-sup 230 \
  --l 150 --exp-constant 300 --opacity-scale 0.3 --azimuth 30 --elevation 30
render -o "$out_dir/renders/drebin-perspective-attenuated.png" --classifier drebin --azimuth -40 \
  --elevation 25 --projection perspective --attenuation on --attenuation-constant 3000000

cat <<MSG
demo: done. Results:
  $out_dir/series/processed/NNNN.png   processed sections with the segmentation merged in
  $out_dir/series/masks/NNNN.png       0/255 masks
  $out_dir/series/previews/NNNN.png    masks overlaid on the raw sections
  $out_dir/series/series.json          per-section summary (threshold, objects, pixels)
  $out_dir/ihc/{merged,mask,preview}.png  nuclei of the IHC section (hematoxylin channel)
  $out_dir/ihc/zoned.png               tissue zones mapped to their gray ranges
  $out_dir/volume/series.ome.tif       the registered series as an OME-TIFF volume (4x4x50 µm)
  $out_dir/volume/transforms.json      every section's transform and registration score
  $out_dir/renders/*.png               ray-cast views (Drebin, Levoy, density classifiers)
MSG
