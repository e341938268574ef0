#!/usr/bin/env bash
# The browser interface's interactivity (bench/web_view_bench.py) on the bundled series: starts
# microvold with web_listen on a free loopback port and a token, captures every section of
# tests/data/deepslice-glta/sections-50pc through the replay camera (looping, so the preview has
# a section after the last capture), waits for the volume, then
# drives headless Chromium. Prints the benchmark's JSON. BUILD_DIR (default build).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
work=$(mktemp -d /tmp/microvol-web-bench.XXXXXX)
trap 'kill "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null; rm -rf "$work"' EXIT
token=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
printf 'tokens:\n  - name: bench\n    role: operator\n    sha256: %s\n' \
  "$(printf %s "$token" | sha256sum | cut -d' ' -f1)" > "$work/tokens.yaml"
printf 'web_listen: 127.0.0.1:%s\ntoken_file: %s\n' "$port" "$work/tokens.yaml" > "$work/microvold.yaml"
series="$PWD/tests/data/deepslice-glta/sections-50pc"
"$build_dir/daemon/microvold" --data-dir "$work/data" --config "$work/microvold.yaml" \
  --replay-root "$PWD/tests/data" --log-level warn &
daemon=$!
cli() { "$build_dir/daemon/cli/microvol" --socket "$work/data/microvold.sock" "$@"; }
for _ in $(seq 100); do cli info >/dev/null 2>&1 && break; sleep 0.1; done
cli session create --specimen bench --pixel-size 4 --thickness 50 --camera "replay:$series?loop=1" >/dev/null
count=$(ls "$series" | grep -c -v '\.json$')
cli capture --session 1 --thickness 0 --count "$count" >/dev/null
cli watch --session 1 --until-slices "$count" --timeout 600 --quiet
/usr/bin/python3 bench/web_view_bench.py "http://127.0.0.1:$port/" "$token" 1 "${DRAG_SECONDS:-4}"
