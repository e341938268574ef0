#!/bin/sh
# Udev.TheRulesParse: config/udev/70-microvol.rules as udev itself reads it. `udevadm test`
# loads every rules file and names each line it cannot use ("<file>:<line> Invalid key ...");
# run in a private mount namespace with the file in /run/udev/rules.d and a scratch /dev, so
# nothing on this machine changes. No device here is a USB3 Vision camera, so the rule is
# parsed, not matched. 77 (skip): no udevadm or unshare, not root, no sysfs, or no mount
# namespace allowed (a restricted container).
#   udev_rules_check.sh RULES_FILE
set -eu
rules=$1
[ "$(id -u)" = 0 ] || { echo "SKIP: needs root (a private mount namespace)"; exit 77; }
command -v udevadm > /dev/null || { echo "SKIP: udevadm is missing (apt-get install udev)"; exit 77; }
command -v unshare > /dev/null || { echo "SKIP: unshare is missing (util-linux)"; exit 77; }
[ -e /sys/class/mem/null ] || { echo "SKIP: no sysfs (/sys/class/mem/null)"; exit 77; }
unshare --mount --propagation private true 2> /dev/null \
  || { echo "SKIP: no private mount namespace here (unshare --mount refused)"; exit 77; }
name=$(basename "$rules")
out=$(unshare --mount --propagation private sh -c '
  mkdir -p /run/udev/rules.d
  mount -t tmpfs tmpfs /run/udev/rules.d
  cp "$1" /run/udev/rules.d/
  mount -t tmpfs tmpfs /dev
  udevadm test --action=add /sys/class/mem/null 2>&1' sh "$rules") || true
echo "$out" | grep -q "Reading rules file: /run/udev/rules.d/$name" \
  || { echo "FAIL: udevadm did not read $name:"; echo "$out" | tail -n 20; exit 1; }
if echo "$out" | grep "/run/udev/rules.d/$name:"; then
  echo "FAIL: udev cannot use the lines above"
  exit 1
fi
echo "PASS: udevadm reads $name without a complaint"
