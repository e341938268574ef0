#!/usr/bin/env bash
# Installs every Debian 12 package that microvol's build, tests, demo and benchmarks need, and
# the npm packages of tests/tools/ngff (from its lock file).
# Idempotent and non-interactive: packages already present are left alone, and `apt-get update`
# runs only when something is missing (and at most once).
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake pkg-config git ca-certificates clang-format
  # the fuzz build (scripts/fuzz.sh): Clang with libFuzzer and the sanitizers' runtimes, and
  # llvm-symbolizer (package llvm), without which the sanitizers cannot name functions and the
  # known third-party leak in tests/lsan.supp, matched by name, fails a run
  clang libclang-rt-14-dev llvm
  # core libraries (see DESIGN.md "Dependencies")
  libexpected-dev libspdlog-dev libfmt-dev nlohmann-json3-dev libcli11-dev
  libopencv-dev libopenimageio-dev openimageio-tools libtbb-dev libglm-dev libpugixml-dev
  libsqlite3-dev libyaml-cpp-dev libtiff-dev
  # exports: Blosc (zstd) for OME-Zarr chunks; the live volume's placed planes kept on disk:
  # xxHash checksums them
  libblosc-dev libxxhash-dev
  # batch reconstruction: Slurm's commands, and for the cluster test a one-node Slurm with munge
  slurm-wlm munge
  # whole-slide images (OpenSlide); libvips-tools: vips makes the tests' pyramidal TIFFs as a
  # slide scanner's software would
  libopenslide-dev libvips-tools
  # the gRPC API (python3-grpcio: the Python client in clients/python)
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc python3-grpcio
  # the browser interface's HTTP server (with TLS through OpenSSL)
  libcpp-httplib-dev
  # camera drivers (libusb: Aravis' pkg-config file needs it; aravis-tools: the fake GigE camera)
  libaravis-dev libusb-1.0-0-dev aravis-tools
  # V4L2 (libv4lconvert, static archives for the in-VM test; libjpeg for its MJPEG path) and
  # libcamera 0.0.3
  libv4l-dev libjpeg62-turbo-dev libcamera-dev libcamera-ipa
  # the V4L2 kernel test: Debian's kernel (fetched with apt-get download), busybox, qemu
  qemu-system-x86 busybox-static cpio xz-utils
  # tests and benchmarks (openssl: certificates for the remote access test; systemd: its
  # systemd-analyze rates the service unit's sandbox, and systemd-container's systemd-nspawn
  # boots it to run the installed unit; udev: udevadm reads the installed rules file)
  libgtest-dev libgmock-dev libbenchmark-dev openssl systemd systemd-container udev
  # peer comparison in bench/peers and independent checks in tests (tifffile: OME-TIFF interop;
  # zarr and numcodecs: OME-Zarr; meshio: PLY/STL meshes)
  python3 python3-numpy python3-opencv python3-tifffile python3-zarr python3-numcodecs
  python3-meshio
  # fsspec and aiohttp: zarr reading the daemon's OME-Zarr over HTTP, as napari does
  python3-fsspec python3-aiohttp
  # the browser tests: a real headless Chromium driven through Selenium
  chromium chromium-driver python3-selenium
  # Node.js: the second OME-Zarr reader (npm @fideus-labs/ngff-zarr, pinned in tests/tools/ngff)
  nodejs
)
# npm comes with Node.js from other sources (NodeSource's package provides it); Debian's own
# nodejs needs Debian's npm.
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -q
  "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The npm packages the tests use, exactly as locked; again only when the lock file changed.
ngff="$(dirname "$0")/../tests/tools/ngff"
if ! cmp -s "$ngff/package-lock.json" "$ngff/node_modules/.microvol-installed-lock"; then
  echo "setup: installing the npm packages of tests/tools/ngff"
  (cd "$ngff" && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error)
  cp "$ngff/package-lock.json" "$ngff/node_modules/.microvol-installed-lock"
fi
