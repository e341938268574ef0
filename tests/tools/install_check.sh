#!/bin/sh
# Test Install.ProgramsConfigUnitAndPythonClient: `cmake --install BUILD --prefix TMP` puts the two
# programs, the configuration, the systemd unit, the udev rules and the Python client (with its generated stubs)
# where the README says, and what it installed runs: both programs print the configured version,
# the configuration is the one microvold checks, the client imports with its stubs from the
# installed tree alone. Usage: install_check.sh BUILD_DIR
set -eu
build=$1
prefix=$(mktemp -d /tmp/microvol-install-XXXXXX)
trap 'rm -rf "$prefix"' EXIT
cmake --install "$build" --prefix "$prefix" >/dev/null
fail() { echo "install check: $*" >&2; exit 1; }
for f in bin/microvold bin/microvol etc/microvol/microvold.yaml lib/systemd/system/microvold.service \
         lib/sysusers.d/microvol.conf lib/udev/rules.d/70-microvol.rules \
         lib/python3/dist-packages/microvol_client/__init__.py \
         lib/python3/dist-packages/microvol/v1/microvol_pb2.py \
         lib/python3/dist-packages/microvol/v1/microvol_pb2_grpc.py; do
  [ -f "$prefix/$f" ] || fail "$f was not installed"
done
version=$(grep -o 'kVersion = "[^"]*"' "$build/generated/microvol/version.h" | cut -d'"' -f2)
"$prefix/bin/microvol" --version | grep -qx "microvol $version" || fail "microvol --version: $("$prefix/bin/microvol" --version)"
"$prefix/bin/microvold" --version | grep -q "$version" || fail "microvold --version: $("$prefix/bin/microvold" --version)"
data=$(mktemp -d /tmp/microvol-install-data-XXXXXX)
"$prefix/bin/microvold" --config "$prefix/etc/microvol/microvold.yaml" --data-dir "$data" --check-config >/dev/null \
  || { rm -rf "$data"; fail "the installed configuration does not pass --check-config"; }
rm -rf "$data"
PYTHONPATH="$prefix/lib/python3/dist-packages" /usr/bin/python3 -c '
import microvol_client
from microvol.v1 import microvol_pb2
assert hasattr(microvol_client, "Client")
assert microvol_pb2.RenderRequest(store_path="/x").store_path == "/x"
' || fail "the installed Python client does not import"
echo "install check: ok ($prefix)"
