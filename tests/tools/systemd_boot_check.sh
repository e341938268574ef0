#!/bin/sh
# Test Systemd.TheInstalledUnitStartsServesAndStops: the unit `cmake --install` puts in place,
# run by a real systemd with its whole sandbox (system-call filter, MemoryDenyWriteExecute,
# ProtectSystem=strict, no capabilities ...). systemd is PID 1 of a systemd-nspawn container of
# this host's /usr (with an empty /etc and /var, as on a first boot) and the installed tree at
# /usr/local. There: systemd-sysusers creates the user from the installed sysusers.d entry, the
# unit reports ready (Type=notify), and a check unit ordered after it, as root:
#   - microvold is active and runs as the user microvol;
#   - `microvol info`, a session on a replay camera (10 sample sections copied into the default
#     replay root), 3 captures processed into the live volume, a render and an OME-TIFF export
#     over the socket: the whole 2D chain, registration and the renderer under the sandbox;
#   - `systemctl stop` ends it within 3 s, result "success", exit status 0; and so do seven more
#     rounds of start, capture, render, export, stop.
# Usage: systemd_boot_check.sh BUILD_DIR SERIES_DIR. Exit 77 (skip): not root, no systemd-nspawn,
# or no container could boot here (nspawn's log says why); a daemon that fails in it is a failure.
set -eu
build=$1
series=$2
[ "$(id -u)" = 0 ] || { echo "skip: systemd-nspawn needs root"; exit 77; }
command -v systemd-nspawn >/dev/null ||
  { echo "skip: systemd-nspawn is missing (apt-get install systemd-container)"; exit 77; }
[ -x /lib/systemd/systemd ] || { echo "skip: systemd is not installed"; exit 77; }

work=$(mktemp -d /tmp/microvol-systemd-XXXXXX)
trap '[ -n "${KEEP_WORK:-}" ] || rm -rf "$work"' EXIT
stage=$work/stage
result=$work/result
mkdir -p "$stage" "$result"
DESTDIR=$stage cmake --install "$build" --prefix /usr/local >/dev/null
unit=$stage/usr/local/lib/systemd/system/microvold.service
grep -q '^ExecStart=/usr/local/bin/microvold ' "$unit" ||
  { echo "the unit does not start /usr/local/bin/microvold (configured with another prefix?)"; exit 1; }
# A daemon built with AddressSanitizer (the debug preset): LeakSanitizer's scan at exit needs
# ptrace, which the unit's system-call filter forbids, so it would fail every stop. Leaks are
# the other tests' to find; ASan's checks of each access still run here.
if ldd "$stage/usr/local/bin/microvold" 2>/dev/null | grep -q libasan; then
  mkdir -p "$unit.d"
  printf '[Service]\nEnvironment=ASAN_OPTIONS=detect_leaks=0\n' > "$unit.d/asan.conf"
fi

# The check, run by systemd once microvold's start job has ended (Wants=, not Requires=: it
# also runs, and reports, when microvold failed).
mkdir -p "$stage/usr/local/libexec" "$stage/usr/local/share/microvol-boot-check"
ls "$series"/*.png | sort | head -n 10 | while read -r f; do
  cp "$f" "$stage/usr/local/share/microvol-boot-check/"
done
cat > "$stage/usr/local/lib/systemd/system/microvol-boot-check.service" <<'EOF'
[Unit]
Description=microvol boot check (CTest)
Wants=microvold.service
After=microvold.service
SuccessAction=poweroff
FailureAction=poweroff
[Service]
Type=oneshot
ExecStart=/usr/local/libexec/microvol-boot-check
StandardOutput=append:/result/check.log
StandardError=append:/result/check.log
EOF
cat > "$stage/usr/local/libexec/microvol-boot-check" <<'EOF'
#!/bin/sh
set -u
out=/result
echo booted > $out/booted
fail() {
  echo "$*" > $out/failure
  systemctl status microvold --no-pager >> $out/check.log 2>&1
  journalctl -b -u microvold --no-pager >> $out/check.log 2>&1
  exit 1
}
systemctl is-active --quiet microvold ||
  fail "microvold.service is not active after its start job ($(systemctl show -p Result --value microvold))"
pid=$(systemctl show -p MainPID --value microvold)
owner=$(stat -c %U "/proc/$pid")
[ "$owner" = microvol ] || fail "microvold runs as $owner, not microvol"
online() { microvol --socket /run/microvol/microvold.sock "$@"; }
online info > $out/info.json || fail "microvol info: no answer on the unit's socket"
replay=/var/lib/microvol/replay/series
mkdir -p $replay && cp /usr/local/share/microvol-boot-check/*.png $replay/ &&
  chown -R microvol:microvol $replay || fail "cannot fill the replay root"
session=$(online session create --specimen boot-check --pixel-size 4 --thickness 50 \
  --camera "replay:$replay" | sed -n 's/.*"id":\([0-9]*\).*/\1/p')
[ -n "$session" ] || fail "session create failed"
online capture --session "$session" --thickness 0 --count 3 > $out/captured.jsonl || fail "capture failed"
online watch --session "$session" --until-slices 3 --timeout 120 --quiet ||
  fail "the 3 slices never reached the live volume"
online render --session "$session" -o $out/render.png --width 128 --height 128 ||
  fail "render failed"
online export --session "$session" -o /var/lib/microvol/exports/boot.ome.tif > /dev/null ||
  fail "export failed"
# Stops: this one and seven more rounds of start, a capture, a render and an export through the
# CLI, stop
# (gRPC's teardown once held 2 of 16 such stops for 10 s: app.cpp).
stop_round() {
  pid=$(systemctl show -p MainPID --value microvold)
  start=$(date +%s%N)
  # When the process itself is gone, apart from when systemd reports the stop.
  ( while [ -d "/proc/$pid" ]; do sleep 0.01; done; date +%s%N > $out/exited ) &
  systemctl stop microvold
  took_ms=$(( ($(date +%s%N) - start) / 1000000 ))
  wait
  exit_ms=$(( ($(cat $out/exited) - start) / 1000000 ))
  echo "stop $1: microvold exited after $exit_ms ms, systemctl stop returned after $took_ms ms" >> $out/check.log
  echo "$took_ms" >> $out/stop_ms
  [ "$(systemctl show -p Result --value microvold)" = success ] ||
    fail "stop $1: result $(systemctl show -p Result --value microvold)"
  [ "$(systemctl show -p ExecMainStatus --value microvold)" = 0 ] ||
    fail "stop $1: exit status $(systemctl show -p ExecMainStatus --value microvold)"
  [ "$took_ms" -lt 3000 ] ||
    fail "stop $1: systemctl stop took $took_ms ms (at most 3000; the process exited after $exit_ms ms)"
}
stop_round 1
for round in 2 3 4 5 6 7 8; do
  systemctl reset-failed microvold  # the start rate limit (5 in 10 s) is not under test
  systemctl start microvold || fail "round $round: microvold did not start again"
  online capture --session "$session" --thickness 0 --count 1 > /dev/null ||
    fail "round $round: capture failed"
  online render --session "$session" -o $out/render.png --width 64 --height 64 > /dev/null ||
    fail "round $round: render failed"
  online export --session "$session" -o "/var/lib/microvol/exports/round$round.ome.tif" > /dev/null ||
    fail "round $round: export failed"
  stop_round $round
done
echo ok > $out/status
EOF
chmod 755 "$stage/usr/local/libexec/microvol-boot-check"

# A bound wait: the container powers itself off when the check ends.
# The host's library links (/etc/alternatives: liblapack and friends) and loader cache come
# along: a real system has them in /etc, the first-boot /etc would not.
timeout "${BOOT_TIMEOUT:-300}" systemd-nspawn --quiet -D / --volatile=yes --register=no --keep-unit \
  --bind-ro=/etc/alternatives --bind-ro=/etc/ld.so.cache \
  --bind-ro="$stage/usr/local:/usr/local" --bind="$result:/result" \
  -b systemd.firstboot=off systemd.wants=microvol-boot-check.service \
  > "$work/boot.log" 2>&1 || true
if [ ! -f "$result/booted" ]; then
  echo "skip: no systemd container booted here; systemd-nspawn said:"
  tail -n 20 "$work/boot.log"
  exit 77
fi
if [ "$(cat "$result/status" 2>/dev/null)" != ok ]; then
  echo "systemd check failed: $(cat "$result/failure" 2>/dev/null || echo 'no verdict (timed out?)')"
  tail -n 60 "$result/check.log" 2>/dev/null || true
  exit 1
fi
echo "systemd check: ok (microvold active as microvol, served a session, render and export;" \
  "8 stops in $(sort -n "$result/stop_ms" | head -n 1)-$(sort -n "$result/stop_ms" | tail -n 1) ms)"
