#!/usr/bin/env bash
# Runs a statically linked test binary inside Debian's own kernel under qemu (software
# emulation, no KVM needed) with the stock vivid module loaded, and exits with the binary's
# verdict. This is how the V4L2 driver meets a real kernel on a machine without cameras.
#
#   tests/kernel/run-in-vm.sh TEST_BINARY [GTEST ARGS...]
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
set -euo pipefail

binary=${1:?usage: run-in-vm.sh TEST_BINARY [ARGS...]}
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
if ldd "$binary" > /dev/null 2>&1; then
  echo "FAIL: $binary is dynamically linked; the initramfs has no shared libraries"
  exit 1
fi

# --- the kernel: Debian's current linux-image for this release, unpacked once ---
package=$(apt-cache depends linux-image-amd64 2> /dev/null \
  | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$package" ] || skip "apt knows no linux-image-amd64 (run apt-get update)"
tree=$cache/$package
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

# --- the initramfs ---
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
initramfs=$work/root
mkdir -p "$initramfs"/{bin,modules,proc,sys,dev,tmp}
cp /bin/busybox "$initramfs/bin/busybox"
cp "$here/init" "$initramfs/init"
chmod +x "$initramfs/init"
cp "$binary" "$initramfs/test"
printf '%s\n' "$@" > "$initramfs/test-args"

# vivid and what it needs, dependencies first; module names use '_' where files may use '-'.
declare -A module_file=()
while IFS= read -r file; do
  name=$(basename "$file" .ko)
  module_file[${name//-/_}]=$file
done < <(find "$tree"/modules -name '*.ko')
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
add_module vivid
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
