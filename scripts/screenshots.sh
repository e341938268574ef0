#!/usr/bin/env bash
# Refreshes docs/screenshots/ (one PNG per screen of the browser interface) by running the
# browser test, which drives a real headless Chromium through every screen. Needs a build.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/screenshots
MICROVOL_SCREENSHOTS="$PWD/docs/screenshots" ctest --test-dir build -L browser --output-on-failure
