#!/usr/bin/env bash
# Regenerates the shipped gain sets with `fofpidctl tune`:
#   control/gains/tuned/ID.toml   the paper's objective (ITSE of tracking), all eight controllers
#   control/gains/robust/ID.toml  worst ratio to the paper over the 5 scenarios, 4 FO structures,
#                                started from the tuned set (--init tuned)
#   control/gains/tuned/fofpd-fopid.toml is then refined (`refine`): it contains ob-fofpid as the
#                                case Kd2 = 0, Kp2 = Ko, so ob-fofpid's tuned gains, refined
#                                and mapped onto it, seed longer fofpd-fopid runs (same SPEC sign box)
#   control/gains/hardware/ID.toml  for the hardware stand-in: tracking on deploy/plants/realistic.toml
#                                (4096-count encoders, noise, delay, lag, friction) on the file's
#                                noise seed, with a tuned derivative filter cut-off, all eight
#                                controllers, in three stages: first (docs/gains/hardware-stage1/)
#                                the worst ratio to the sensor floor of the file's plant and of the
#                                same plant with two more samples of delay (a delay margin), from
#                                the tuned set; then the same with the margin plant allowed 3 times
#                                the file's ratio (--margin-tolerance: the file's tracking is
#                                minimised, the later measurement only has to be survived), from
#                                the tuned set (docs/gains/hardware-stage2/), then from all three
#                                sets in one league (docs/gains/hardware-stage3/), and last the
#                                same objective with the file's friction compensated
#                                (--compensate-friction), from the tuned and the stage-3 sets
#                                (control/gains/hardware/)
# Usage: scripts/tune-shipped.sh [tuned|robust|refine|hardware|all]
#   (a full `all` takes about 120 min on 2 cores; `hardware` about 75)
# The seeds and settings are recorded in each file; the result does not depend on the thread count.
# Each tune shows its progress: a bar on a terminal, a line every 10 s where stderr goes to a log.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p fofpidctl
ctl=target/release/fofpidctl
what=${1:-all}
if [[ $what == tuned || $what == all ]]; then
  for c in fofpd-fopid iofpd-iopid tb-fofpid tb-iofpid ob-fofpid ob-iofpid fofpd-i iofpd-i; do
    # fofpd-fopid gets a larger budget (200 fixtures): at 100 it stops at 2.907e-6, above the paper.
    fixtures=100; [[ $c == fofpd-fopid ]] && fixtures=200
    $ctl tune --controller "$c" --players 40 --teams 5 --fixtures "$fixtures" --seed 1 --bounds signs \
      --objective tracking --out "control/gains/tuned/$c.toml" --history "control/gains/tuned/$c.history.csv"
  done
fi
if [[ $what == robust || $what == all ]]; then
  for c in fofpd-fopid tb-fofpid ob-fofpid fofpd-i; do
    $ctl tune --controller "$c" --players 40 --teams 5 --fixtures 30 --seed 1 --bounds signs \
      --init tuned --objective worst-ratio:all --out "control/gains/robust/$c.toml" --history "control/gains/robust/$c.history.csv"
  done
fi
if [[ $what == hardware || $what == all ]]; then
  hw="--players 40 --teams 5 --fixtures 100 --seed 1 --bounds signs --objective tracking
      --plant deploy/plants/realistic.toml --seeds 1 --delay-margin 2 --over-seeds worst-floor-ratio --tune-filter"
  tol=3
  for c in fofpd-fopid ob-fofpid tb-fofpid fofpd-i iofpd-iopid ob-iofpid tb-iofpid iofpd-i; do
    s1=docs/gains/hardware-stage1/$c s2=docs/gains/hardware-stage2/$c s3=docs/gains/hardware-stage3/$c
    # shellcheck disable=SC2086
    $ctl tune --controller "$c" $hw --init tuned --out "$s1.toml" --history "$s1.history.csv"
    # shellcheck disable=SC2086
    $ctl tune --controller "$c" $hw --init tuned --margin-tolerance "$tol" --out "$s2.toml" --history "$s2.history.csv"
    # Both starts in one league: which one leads to the better set differs by structure.
    # shellcheck disable=SC2086
    $ctl tune --controller "$c" $hw --init tuned --init "$s1.toml" --init "$s2.toml" --margin-tolerance "$tol" \
      --out "$s3.toml" --history "$s3.history.csv"
    # The friction the file declares, compensated (a nominal friction on the reference velocity).
    # shellcheck disable=SC2086
    $ctl tune --controller "$c" $hw --init tuned --init "$s3.toml" --margin-tolerance "$tol" --compensate-friction \
      --out "control/gains/hardware/$c.toml" --history "control/gains/hardware/$c.history.csv"
  done
fi
if [[ $what == refine || $what == all ]]; then
  # The chain behind the shipped tuned/ob-fofpid.toml and tuned/fofpd-fopid.toml (each stage
  # starts from the previous stage's files, so it is reproducible from these seeds):
  # ob-fofpid gets 2 × 300 more fixtures from its tuned set; fofpd-fopid contains ob-fofpid
  # (Kd2 = 0, Kp2 = Ko), so those gains, mapped, seed fofpd-fopid runs on the tracking
  # objective (reaching 1.6187e-6, shipped as docs/gains/fofpd-fopid-tracking.toml: above the
  # paper on `combined`), and then two runs of `tracking-within:all` (tracking ITSE among sets
  # at or below the paper on the other four scenarios) give the shipped fofpd-fopid set.
  w=$(mktemp -d)
  cp control/gains/tuned/fofpd-fopid.toml "$w/base.toml"
  $ctl tune --controller ob-fofpid --init control/gains/tuned/ob-fofpid.toml --bounds signs --fixtures 300 \
    --seed 2 --restarts 2 --out "$w/ob-fofpid.toml"
  python3 - "$w/ob-fofpid.toml" "$w/seed.toml" <<'PY'
import re, sys
s = open(sys.argv[1]).read()
out = 'controller = "fofpd-fopid"\ndescription = "ob-fofpid gains mapped onto fofpd-fopid (Kp2 = Ko, Kd2 = 0)"\n'
for j in (1, 2, 3):
    sec = s[s.index(f"[L{j}]"):].split("\n\n")[0]
    v = dict(re.findall(r"^(\w+) = (\S+)$", sec, re.M))
    out += f"\n[L{j}]\nKp1 = {v['Kp']}\nKp2 = {v['Ko']}\nKd1 = {v['Kd']}\nKd2 = 0.0\nKi = {v['Ki']}\nmu1 = {v['mu']}\nmu2 = 0.5\nlambda = {v['lambda']}\n"
open(sys.argv[2], "w").write(out)
PY
  t="--controller fofpd-fopid --bounds signs"
  $ctl tune $t --init "$w/seed.toml" --init "$w/base.toml" --fixtures 150 --seed 5 --out "$w/f1.toml"
  $ctl tune $t --init "$w/f1.toml" --fixtures 300 --seed 6 --out "$w/f2.toml"
  $ctl tune $t --init "$w/f2.toml" --fixtures 300 --seed 7 --out docs/gains/fofpd-fopid-tracking.toml \
    --history docs/gains/fofpd-fopid-tracking.history.csv
  $ctl tune $t --objective tracking-within:all --init "$w/base.toml" --init "$w/f2.toml" --fixtures 150 --seed 8 \
    --out "$w/c1.toml"
  $ctl tune $t --objective tracking-within:all --init docs/gains/fofpd-fopid-tracking.toml --init "$w/c1.toml" \
    --fixtures 150 --seed 9 --out control/gains/tuned/fofpd-fopid.toml --history control/gains/tuned/fofpd-fopid.history.csv
  mv "$w/ob-fofpid.toml" control/gains/tuned/ob-fofpid.toml
  mv "$w/ob-fofpid.history.csv" control/gains/tuned/ob-fofpid.history.csv
  rm -rf "$w"
fi
