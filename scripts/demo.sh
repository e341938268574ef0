#!/usr/bin/env bash
# The README's main job. For now (offline pipeline): sets up and builds microvol, then runs the 2D
# slice pipeline over the bundled sample series and a real IHC section, writing results to out/.
# The daemon issue turns this into the full daemon run (capture -> process -> render -> export).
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
mkdir -p "$out_dir/ihc"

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

cat <<MSG
demo: done. Results:
  $out_dir/series/processed/NNNN.png   processed sections with the segmentation merged in
  $out_dir/series/masks/NNNN.png       0/255 masks
  $out_dir/series/previews/NNNN.png    masks overlaid on the raw sections
  $out_dir/series/series.json          per-section summary (threshold, objects, pixels)
  $out_dir/ihc/{merged,mask,preview}.png  nuclei of the IHC section (hematoxylin channel)
  $out_dir/ihc/zoned.png               tissue zones mapped to their gray ranges
MSG
