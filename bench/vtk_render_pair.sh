# shellcheck shell=bash disable=SC2154  # build_dir and results: the sourcing script's
# Sourced by bench/run.sh and bench/render_other_volumes.sh (not run on its own).
# vtk_render_pair VOLUME FAVOURABLE_JSON DEFAULTS_JSON: VTK's fixed-point ray caster
# (bench/peers/vtk_render_peer.py) on VOLUME at 512x512, shading on, step 1, 2 threads, first at
# the favourable settings (BM_Render's classifier), then at the defaults: the density classifier
# microvol fits to the volume, given to VTK as microvol's own render reports it. Needs
# $build_dir and $results.
vtk_render_pair() {
  local fitted
  fitted=$("$build_dir/daemon/cli/microvol" render "$1" -o "$results/fitted.png" --width 16 \
    --height 16 | /usr/bin/python3 -c 'import json, sys; d = json.load(sys.stdin)["classifier"]["density"]
print("--l-inf", d["l_inf"], "--l-sup", d["l_sup"], "--l", d["l"], "--exp-constant",
      d["exp_constant"], "--opacity-scale", d["opacity_scale"])')
  xvfb-run -a /usr/bin/python3 bench/peers/vtk_render_peer.py "$1" \
    --size 512 --threads 2 --step 1 --exp-constant 200 --opacity-scale 0.5 --repeat 5 > "$2"
  # shellcheck disable=SC2086  # the classifier's options, split into words
  xvfb-run -a /usr/bin/python3 bench/peers/vtk_render_peer.py "$1" \
    --size 512 --threads 2 --step 1 --repeat 5 $fitted > "$3"
}
