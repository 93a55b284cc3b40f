#!/usr/bin/env bash
# The services under a real systemd: boots a minimal Debian root with systemd-nspawn, installs
# the binaries with the README's own "Run it as a service" steps (read from README.md, so the
# test and the documentation cannot drift apart), and runs scripts/systemd-e2e-inside.sh in it
# as a boot-time unit: READY, status against `ps -L`, a VALID run as the service user, restart
# after kill -9, watchdog restart after SIGSTOP, journald priorities and fields, root's access
# error, stop time. Writes results.jsonl (one check per line) and the container's journal to
# OUT_DIR, prints a table, exits 1 if a check failed.
#
# usage: scripts/systemd-e2e.sh BIN_DIR [OUT_DIR]
#        scripts/systemd-e2e.sh --root-only    (builds the cached root, boots nothing)
#   BIN_DIR holds fofpidd, plant-sim, fofpidctl (e.g. target/release).
# It skips (exit 0, saying why on a line that starts with SKIP) where it cannot run: not
# root, neither mmdebstrap nor debootstrap, no systemd-nspawn, no Debian mirror. The Debian
# root is built with mmdebstrap where it is installed (about twice as fast as debootstrap: it
# downloads with apt and writes the tarball itself; 27 s against 60 s on Zen 1), else with
# debootstrap, and cached as a tarball under target/systemd-e2e/ (keyed by tool, suite and
# package list; FOFPID_E2E_CACHE moves it, FOFPID_E2E_BOOTSTRAP=debootstrap picks the older
# tool); every run unpacks a fresh copy into a private temporary directory. The root is built
# at idle priority (SCHED_IDLE, idle I/O class): it takes only what nothing else on the machine
# wants, so it can run beside real-time tests (the e2e test builds it with --root-only before
# it takes the test lock for the boot).
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
usage="usage: systemd-e2e.sh BIN_DIR [OUT_DIR] | systemd-e2e.sh --root-only"
root_only=""
if [ "${1:-}" = --root-only ]; then
  root_only=1
  [ $# = 1 ] || { echo "$usage" >&2; exit 2; }
else
  bin=$(cd "${1:?$usage}" && pwd)
  out=${2:-}
fi
suite=bookworm
mirror=${FOFPID_E2E_MIRROR:-http://deb.debian.org/debian}
packages=systemd,systemd-sysv,dbus,sudo,procps
boot_timeout=${FOFPID_E2E_TIMEOUT:-300}

skip() {
  echo "SKIP systemd e2e: $*"
  exit 0
}

[ "$(id -u)" = 0 ] || skip "needs root (mmdebstrap or debootstrap, and systemd-nspawn)"
tool=${FOFPID_E2E_BOOTSTRAP:-}
case "$tool" in
  "") if command -v mmdebstrap >/dev/null; then
        tool=mmdebstrap
      elif command -v debootstrap >/dev/null; then
        tool=debootstrap
      else
        skip "neither mmdebstrap nor debootstrap is installed (apt-get install mmdebstrap)"
      fi ;;
  mmdebstrap | debootstrap)
    command -v "$tool" >/dev/null || skip "FOFPID_E2E_BOOTSTRAP=$tool, which is not installed" ;;
  *) echo "error: FOFPID_E2E_BOOTSTRAP must be mmdebstrap or debootstrap, not \`$tool'" >&2
     exit 2 ;;
esac
command -v systemd-nspawn >/dev/null || skip "systemd-nspawn is not installed (apt-get install systemd-container)"
if [ -z "$root_only" ]; then
  for b in fofpidd plant-sim fofpidctl; do
    [ -x "$bin/$b" ] || { echo "error: $bin/$b is missing (cargo build --release)" >&2; exit 2; }
  done
fi
# The bootstrap's priority: the idle scheduling class for its CPU and its disk.
idle=()
command -v chrt >/dev/null && idle+=(chrt --idle 0)
command -v ionice >/dev/null && idle+=(ionice -c 3)

cache=${FOFPID_E2E_CACHE:-$repo/target/systemd-e2e}
mkdir -p "$cache"
key="$tool-$suite-minbase-$(printf '%s' "$packages" | sha256sum | cut -c1-12)"
tarball="$cache/$key.tar"

work=$(mktemp -d /var/tmp/fofpid-systemd-e2e.XXXXXX)
cleanup() { rm -rf "$work"; }
trap cleanup EXIT

t0=$(date +%s.%N)
if [ ! -s "$tarball" ]; then
  echo "building the Debian root ($suite, minbase + $packages) with $tool into $tarball ..."
  # Nothing of the host is in it; the tarball is written whole, then renamed.
  if [ "$tool" = mmdebstrap ]; then
    if ! "${idle[@]}" mmdebstrap --variant=minbase --format=tar --include="$packages" "$suite" "$tarball.part.$$" "$mirror" \
      >"$work/bootstrap.log" 2>&1; then
      tail -5 "$work/bootstrap.log"
      rm -f "$tarball.part.$$"
      skip "mmdebstrap of $suite from $mirror failed (no mirror reachable?)"
    fi
  else
    if ! "${idle[@]}" debootstrap --variant=minbase --include="$packages" "$suite" "$work/build" "$mirror" \
      >"$work/bootstrap.log" 2>&1; then
      tail -5 "$work/bootstrap.log"
      skip "debootstrap of $suite from $mirror failed (no mirror reachable?)"
    fi
    tar -C "$work/build" -cf "$tarball.part.$$" .
    rm -rf "$work/build"
  fi
  mv "$tarball.part.$$" "$tarball"
fi
if [ -n "$root_only" ]; then
  echo "root ready: $tarball ($(awk "BEGIN{printf \"%.1f\", $(date +%s.%N) - $t0}") s)"
  exit 0
fi
root="$work/root"
mkdir -p "$root"
tar -C "$root" -xf "$tarball"
t_root=$(date +%s.%N)

# What the README's install steps need inside: the repository's deploy/ and README.md, and the
# binaries where `cargo build --release` would have put them.
mkdir -p "$root/src/target/release" "$root/out"
cp -a "$repo/deploy" "$repo/README.md" "$root/src/"
install -m 755 "$bin/fofpidd" "$bin/plant-sim" "$bin/fofpidctl" "$root/src/target/release/"
install -m 755 "$repo/scripts/systemd-e2e-inside.sh" "$root/src/e2e-inside.sh"

# The README's steps, verbatim but for `sudo` (the unit runs as root), the build (done) and
# the operator's group membership (no operator logs in here).
awk '/^## Run it as a service/{s=1} s&&/^```sh/{c=1; next} c&&/^```/{exit} c' "$repo/README.md" \
  | grep -v -e '^cargo build' -e 'usermod' | sed -e 's/^sudo //' -e 's/&& sudo /\&\& /g' \
  >"$root/src/install-steps.sh"
grep -q 'systemctl' "$root/src/install-steps.sh" \
  || { echo "error: no install steps found under \"Run it as a service\" in README.md" >&2; exit 2; }

cat >"$root/etc/systemd/system/fofpid-e2e.service" <<'EOF'
[Unit]
Description=fofpid systemd e2e checks
After=multi-user.target
[Service]
Type=oneshot
WorkingDirectory=/src
ExecStart=/src/e2e-inside.sh /out
ExecStopPost=/bin/systemctl --no-block poweroff
StandardOutput=journal+console
TimeoutStartSec=240
[Install]
WantedBy=multi-user.target
EOF
ln -sf /etc/systemd/system/fofpid-e2e.service \
  "$root/etc/systemd/system/multi-user.target.wants/fofpid-e2e.service"

mkdir -p "$work/out"
echo "booting $suite under systemd-nspawn (root ready in $(awk "BEGIN{printf \"%.1f\", $t_root - $t0}") s) ..."
set +e
timeout "$boot_timeout" systemd-nspawn -q -D "$root" -b --register=no --keep-unit \
  --console=read-only --bind="$work/out:/out" >"$work/console.log" 2>&1 </dev/null &
wait $!
rc=$?
set -e
t_end=$(date +%s.%N)
if [ -n "$out" ]; then
  mkdir -p "$out"
  cp -a "$work/out/." "$out/" 2>/dev/null || true
  cp "$work/console.log" "$out/console.log"
fi
if [ ! -s "$work/out/results.jsonl" ]; then
  tail -30 "$work/console.log"
  if grep -q -e 'Failed to' -e 'not supported' "$work/console.log" && ! grep -q 'Reached target' "$work/console.log"; then
    skip "systemd-nspawn could not boot the root here (exit $rc; see the console above)"
  fi
  echo "error: the checks wrote no results (nspawn exit $rc)" >&2
  exit 1
fi
python3 - "$work/out/results.jsonl" "$(awk "BEGIN{print $t_end - $t0}")" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
w = max(len(r["check"]) for r in rows)
bad = [r for r in rows if not r["ok"]]
for r in rows:
    ms = f'{r["ms"]:8.1f} ms' if r.get("ms") is not None else " " * 11
    print(f'{"ok  " if r["ok"] else "FAIL"} {r["check"]:<{w}} {ms}  {r.get("detail", "")}')
done = any(r["check"] == "finished" for r in rows)
print(f"{len(rows) - len(bad)}/{len(rows)} checks passed, {float(sys.argv[2]):.0f} s in all"
      + ("" if done else "; the checks did not finish"))
sys.exit(1 if bad or not done else 0)
EOF
