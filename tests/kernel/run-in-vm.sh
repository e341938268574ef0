#!/usr/bin/env bash
# Runs a test binary inside Debian's own kernel under qemu (software emulation, no KVM needed)
# with a virtual camera module loaded, and exits with the binary's verdict. This is how the V4L2
# and libcamera drivers meet a real kernel on a machine without cameras.
#
#   tests/kernel/run-in-vm.sh [--vimc] TEST_BINARY [GTEST ARGS...]
#
# The camera: the stock vivid module, or with --vimc the kernel's vimc (libcamera's virtual
# camera), which Debian builds no module of: it is built out of tree from Debian's
# linux-source package with that kernel's headers (fetched with apt-get download, cached) — the
# module's vermagic matches, and it loads unsigned. A dynamically linked binary brings its
# shared libraries (ldd), and libcamera's IPA modules and data when it uses libcamera.
#
# Steps: fetch linux-image-<version>-amd64 with `apt-get download` (cached), take the
# uncompressed vmlinux out of its vmlinuz (about twice as fast to boot under TCG), resolve
# vivid's module dependencies from their `depends=` fields (the package has no modules.dep),
# pack busybox, the modules, tests/kernel/init and the binary into an initramfs, boot it, and
# read the verdict line init prints (qemu itself exits 0 whatever happened).
#
# Exit: the binary's status; 77 when the VM cannot be built here (the reason is printed).
#   MICROVOL_KERNEL_CACHE  where the kernel package is kept (default ~/.cache/microvol/kernel)
#   MICROVOL_VM_TIMEOUT    seconds before the VM is killed (default 300)
#   MICROVOL_VM_ENV        NAME=VALUE words exported to the binary in the VM
set -euo pipefail

camera_module=vivid
if [ "${1:-}" = --vimc ]; then
  camera_module=vimc
  shift
fi
binary=${1:?usage: run-in-vm.sh [--vimc] TEST_BINARY [ARGS...]}
shift
here=$(cd "$(dirname "$0")" && pwd)
cache=${MICROVOL_KERNEL_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/microvol/kernel}
vm_timeout=${MICROVOL_VM_TIMEOUT:-300}

skip() {
  echo "SKIP: $*"
  exit 77
}

command -v qemu-system-x86_64 > /dev/null || skip "qemu-system-x86_64 is missing (apt-get install qemu-system-x86)"
[ -x /bin/busybox ] && ! ldd /bin/busybox > /dev/null 2>&1 \
  || skip "/bin/busybox is missing or not static (apt-get install busybox-static)"
command -v cpio > /dev/null || skip "cpio is missing (apt-get install cpio)"

# --- the kernel: Debian's current linux-image for this release, unpacked once ---
package=$(apt-cache depends linux-image-amd64 2> /dev/null \
  | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$package" ] || skip "apt knows no linux-image-amd64 (run apt-get update)"
tree=$cache/$package
# One filler of the cache at a time: the two kernel tests start together on a fresh machine, and
# each would otherwise remove the other's half-fetched tree (seen: the second failed in 9 s).
mkdir -p "$cache"
exec 9> "$cache/.lock"
flock 9
if [ ! -f "$tree/vmlinux" ]; then
  echo "kernel: fetching $package into $cache"
  rm -rf "$tree.partial"
  mkdir -p "$tree.partial"
  (cd "$tree.partial" && apt-get download "$package" > /dev/null 2>&1) \
    || skip "apt-get download $package failed (no Debian mirror reachable?)"
  dpkg -x "$tree.partial"/*.deb "$tree.partial/root"
  vmlinuz=$(ls "$tree.partial"/root/boot/vmlinuz-*)
  # The bzImage carries the kernel as an xz stream: find its magic and decompress the rest.
  python3 - "$vmlinuz" "$tree.partial/vmlinux" << 'EOF'
import lzma, sys
data = open(sys.argv[1], 'rb').read()
start = data.find(b'\xfd7zXZ\x00')
if start < 0:
    sys.exit('no xz stream in ' + sys.argv[1])
kernel = lzma.LZMADecompressor().decompress(data[start:])
if kernel[:4] != b'\x7fELF':
    sys.exit('the xz stream in %s is not an ELF kernel' % sys.argv[1])
open(sys.argv[2], 'wb').write(kernel)
EOF
  mv "$tree.partial/root/lib/modules" "$tree.partial/modules"
  rm -rf "$tree.partial/root" "$tree.partial"/*.deb
  rm -rf "$tree"
  mv "$tree.partial" "$tree"
fi

# --- vimc, built out of tree for that kernel (once) ---
if [ "$camera_module" = vimc ] && [ ! -f "$tree/vimc/vimc.ko" ]; then
  version=${package#linux-image-}
  series=$(echo "$version" | cut -d. -f1-2)  # 6.1
  build=$tree/vimc.partial
  rm -rf "$build"
  mkdir -p "$build"
  echo "kernel: building vimc for $version from linux-source-$series"
  (cd "$build" && apt-get download -o APT::Sandbox::User=root "linux-source-$series" \
    "linux-headers-$version" "linux-headers-${version%-amd64}-common" "linux-kbuild-$series" \
    > /dev/null 2>&1) || skip "apt-get download of the kernel source and headers failed"
  for deb in "$build"/*.deb; do dpkg -x "$deb" "$build/root"; done
  headers=$build/root/usr/src/linux-headers-$version
  # Debian's header stub includes the common headers by their installed path.
  sed -i "s|include /usr/src/|include $build/root/usr/src/|" "$headers/Makefile"
  tar -xJf "$build/root/usr/src/linux-source-$series.tar.xz" -C "$build" \
    --wildcards "linux-source-$series/drivers/media/test-drivers/vimc/*"
  source_dir=$build/linux-source-$series/drivers/media/test-drivers/vimc
  make -C "$headers" M="$source_dir" CONFIG_VIDEO_VIMC=m modules > "$build/make.log" 2>&1 \
    || { tail -n 20 "$build/make.log"; echo "FAIL: vimc did not build"; exit 1; }
  mkdir -p "$tree/vimc"
  cp "$source_dir/vimc.ko" "$tree/vimc/vimc.ko"
  rm -rf "$build"
fi

flock -u 9

# --- the initramfs ---
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
initramfs=$work/root
mkdir -p "$initramfs"/{bin,modules,proc,sys,dev,tmp,run}
cp /bin/busybox "$initramfs/bin/busybox"
cp "$here/init" "$initramfs/init"
chmod +x "$initramfs/init"
cp "$binary" "$initramfs/test"
printf '%s\n' "$@" > "$initramfs/test-args"
# Extra environment for the binary (e.g. MICROVOL_VM_ENV='LIBCAMERA_LOG_LEVELS=*:DEBUG').
printf '%s\n' ${MICROVOL_VM_ENV:-} > "$initramfs/test-env"

# A dynamically linked program's libraries, at their own paths (the loader's included).
copy_libraries() {
  local library
  for library in $(ldd "$1" 2> /dev/null | grep -o '/[^ ]*' | sort -u); do
    [ -e "$initramfs$library" ] && continue
    mkdir -p "$initramfs$(dirname "$library")"
    cp -L "$library" "$initramfs$library"
  done
}
if ldd "$binary" > /dev/null 2>&1; then
  copy_libraries "$binary"
  if ldd "$binary" | grep -q libcamera; then
    # libcamera's IPA modules and their isolating proxies, and its data files.
    ipa=/usr/lib/x86_64-linux-gnu/libcamera
    mkdir -p "$initramfs$ipa" "$initramfs/usr/share"
    cp -a "$ipa/." "$initramfs$ipa/"
    cp -a /usr/share/libcamera "$initramfs/usr/share/"
    for file in "$ipa"/*; do copy_libraries "$file"; done
  fi
fi

# vivid and what it needs, dependencies first; module names use '_' where files may use '-'.
declare -A module_file=()
while IFS= read -r file; do
  name=$(basename "$file" .ko)
  module_file[${name//-/_}]=$file
done < <(find "$tree"/modules -name '*.ko')
[ "$camera_module" = vimc ] && module_file[vimc]=$tree/vimc/vimc.ko
declare -A loaded=()
order=()
add_module() {
  local name=${1//-/_}
  [ -n "${loaded[$name]:-}" ] && return 0
  loaded[$name]=1
  local file=${module_file[$name]:-}
  [ -n "$file" ] || { echo "FAIL: module $name is not in $package"; exit 1; }
  local dependencies
  dependencies=$(tr '\0' '\n' < "$file" | sed -n 's/^depends=//p' | head -n 1)
  local dependency
  for dependency in ${dependencies//,/ }; do
    add_module "$dependency"
  done
  order+=("$name")
  cp "$file" "$initramfs/modules/$name.ko"
}
add_module "$camera_module"
printf '%s\n' "${order[@]}" > "$initramfs/modules/order"

(cd "$initramfs" && find . | cpio -o -H newc --quiet | gzip -1) > "$work/initramfs.gz"

# --- boot ---
console=$work/console.log
echo "kernel: booting $package with $(basename "$binary") (modules: ${order[*]})"
status=0
timeout --kill-after=5 "$vm_timeout" qemu-system-x86_64 -accel tcg -smp 2 -m 1024 \
  -nographic -no-reboot -nodefaults -serial stdio \
  -kernel "$tree/vmlinux" -initrd "$work/initramfs.gz" \
  -append "console=ttyS0 panic=-1 quiet loglevel=3" < /dev/null > "$console" 2>&1 || status=$?
tr -d '\r' < "$console"
if [ "$status" -ne 0 ]; then
  echo "FAIL: qemu ended with status $status (timeout ${vm_timeout}s?)"
  exit 1
fi
verdict=$(tr -d '\r' < "$console" | sed -n 's/^MICROVOL_VM_EXIT=\([0-9]*\)$/\1/p' | tail -n 1)
if [ -z "$verdict" ]; then
  echo "FAIL: the VM printed no verdict (the test binary never finished)"
  exit 1
fi
exit "$verdict"
