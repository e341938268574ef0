#!/usr/bin/env bash
# The README's main job: sets up and builds microvol, starts microvold with the replay driver
# playing the bundled sample series as a camera, creates a session (pixel size and thickness
# stated), captures every section through the daemon, waits until all are processed and
# registered into the live volume, renders views and exports the volume over gRPC, and stops
# the daemon. Around it, the offline tools on the same data: the 2D chain over the series, nuclei
# and zones of a real IHC section, and renders of the exported volume with each classifier.
# Everything lands in out/.
#   BUILD_DIR  build folder (default: build)    OUT_DIR  results (default: out)
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir=${BUILD_DIR:-build}
out_dir=${OUT_DIR:-out}

bash scripts/setup.sh
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j "$(nproc)" --target microvol microvold
microvol="$build_dir/daemon/cli/microvol"
microvold="$build_dir/daemon/microvold"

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
  --threshold 60 --disk 3 --min-size 20 --previews

# 2. A real IHC section with hematoxylin nuclei: segmentation with mask and preview.
echo "demo: segmenting nuclei in tests/data/ihc-colon/ihc.png"
"$microvol" segment tests/data/ihc-colon/ihc.png -o "$out_dir/ihc/merged.png" --median 3 \
  --channel hematoxylin --threshold 170 --disk 3 --min-size 20 --mask-out "$out_dir/ihc/mask.png" \
  --preview-out "$out_dir/ihc/preview.png" --slice-index 1

# 3. Tissue zones from QuPath-style outlines (GeoJSON), compressed into gray ranges.
echo "demo: mapping tissue zones of the IHC section"
"$microvol" zones tests/data/ihc-colon/ihc.png --geojson config/examples/zones-ihc.geojson \
  --table config/examples/zones-tissues.json -o "$out_dir/ihc/zoned.png" \
  --labels-out "$out_dir/ihc/zone-labels.png"

# 4. The daemon: the series played by the replay driver as the session's camera, in section
#    order (links named by section number), captured slice by slice as at the microtome. The
#    sections are every 5th of a series; pixel size and thickness are stated assumptions
#    (tests/data/deepslice-glta/SOURCE.txt): 4 µm pixels at this 50 % size, 5 x 10 µm apart.
mkdir -p "$out_dir/camera"
for k in "${!slices[@]}"; do
  ln -s "$(realpath "${slices[$k]}")" "$out_dir/camera/$(printf %03d "$k").png"
done
socket_dir=$(mktemp -d)
socket="$socket_dir/microvold.sock"
mkdir -p "$out_dir/volume"
# Clients may point the daemon only at its roots: it replays out/camera and exports into out/volume.
"$microvold" --data-dir "$out_dir/daemon-data" --socket "$socket" --log-level warn \
  --replay-root "$(realpath "$out_dir/camera")" --export-root "$(realpath "$out_dir/volume")" &
daemon_pid=$!
trap 'kill "$daemon_pid" 2>/dev/null; wait "$daemon_pid" 2>/dev/null; rm -rf "$socket_dir"' EXIT
online() { "$microvol" --socket "$socket" "$@"; }
for _ in $(seq 100); do online info > /dev/null 2>&1 && break; sleep 0.1; done
online info > /dev/null
session=$(online session create --specimen "mouse brain (DeepSlice GLTa)" --stain DAB \
  --pixel-size 4 --thickness 50 --camera "replay:$(realpath "$out_dir/camera")" \
  | sed -n 's/.*"id":\([0-9]*\).*/\1/p')
echo "demo: microvold session $session: capturing ${#slices[@]} sections through the daemon"
online capture --session "$session" --thickness 50 --count "${#slices[@]}" > "$out_dir/volume/captured.jsonl"
online watch --session "$session" --until-slices "${#slices[@]}" --timeout 300 --quiet
echo "demo: rendering the live volume and exporting it"
online render --session "$session" -o "$out_dir/renders/drebin-az30-el30.png" --width 512 \
  --height 512 --classifier drebin --azimuth 30 --elevation 30
online render --session "$session" -o "$out_dir/renders/drebin-az120-el20.png" --width 512 \
  --height 512 --classifier drebin --azimuth 120 --elevation 20
online render --session "$session" -o "$out_dir/renders/drebin-perspective-attenuated.png" \
  --width 512 --height 512 --classifier drebin --azimuth -40 --elevation 25 \
  --projection perspective --attenuation on --attenuation-constant 3000000
# No classifier parameters: each classifier is fitted to the volume's gray levels (the one used
# is printed, to reproduce it with --classifier-file).
online render --session "$session" -o "$out_dir/renders/levoy-az30-el30.png" --width 512 \
  --height 512 --classifier levoy --azimuth 30 --elevation 30
online render --session "$session" -o "$out_dir/renders/density-az30-el30.png" --width 512 \
  --height 512 --classifier density --azimuth 30 --elevation 30
online export --session "$session" -o "$out_dir/volume/series.ome.tif"
rm -rf "$out_dir/volume/series.ome.zarr"  # an OME-Zarr store is never overwritten in place
online export --session "$session" -o "$out_dir/volume/series.ome.zarr"
online export --session "$session" -o "$out_dir/volume/tissue.stl" --iso 200
online slices --session "$session" > "$out_dir/volume/slices.jsonl"
kill "$daemon_pid"
wait "$daemon_pid" || true
trap 'rm -rf "$socket_dir"' EXIT

# 5. The exported volume is a plain OME-TIFF: the offline renderer (and Fiji, napari...) open it.
echo "demo: rendering the exported volume offline"
"$microvol" render "$out_dir/volume/series.ome.tif" --width 512 --height 512 --classifier drebin \
  --azimuth 210 --elevation -20 -o "$out_dir/renders/offline-drebin-az210.png"

cat <<MSG
demo: done. Results:
  $out_dir/series/processed/NNNN.png   processed sections with the segmentation merged in
  $out_dir/series/masks/NNNN.png       0/255 masks
  $out_dir/series/previews/NNNN.png    masks overlaid on the raw sections
  $out_dir/series/series.json          per-section summary (threshold, objects, pixels)
  $out_dir/ihc/{merged,mask,preview}.png  nuclei of the IHC section (hematoxylin channel)
  $out_dir/ihc/zoned.png               tissue zones mapped to their gray ranges
  $out_dir/volume/series.ome.tif       the live volume microvold built, exported (4x4x50 µm)
  $out_dir/volume/series.ome.zarr      the same as an OME-Zarr pyramid (napari, Fiji/MoBIE)
  $out_dir/volume/tissue.stl           the tissue's surface mesh in µm (gray level 200)
  $out_dir/volume/slices.jsonl         every captured slice as the daemon stored it
  $out_dir/daemon-data/                microvold's store: catalog.sqlite and the raw slices
  $out_dir/renders/*.png               views rendered by microvold (Drebin, Levoy, density)
  $out_dir/renders/offline-*.png       the exported volume rendered offline
MSG
