#!/bin/sh
# The build enforces the layering (cmake/MicrovolHeaders.cmake): a probe linking microvol_stages
# and microvol_io compiles with their headers (layering_allowed) and fails to find the
# renderer's (layering_forbidden), which it does not link — for that reason and no other.
#   $1: the build folder.
set -u
build=$1
if ! out=$(cmake --build "$build" --target layering_allowed 2>&1); then
    echo "$out"
    echo "FAIL: the probe could not include the headers of the libraries it links"
    exit 1
fi
if out=$(cmake --build "$build" --target layering_forbidden 2>&1); then
    echo "FAIL: a target that does not link microvol_render included its header"
    exit 1
fi
if ! echo "$out" | grep -q 'pipeline/render/renderer.h: No such file or directory'; then
    echo "$out"
    echo "FAIL: the forbidden probe failed, but not because the renderer's header is out of reach"
    exit 1
fi
echo "layering holds: linked headers found, the unlinked renderer's header not found"
