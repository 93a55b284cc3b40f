#!/usr/bin/env bash
# Regenerates the shipped gain sets with `fofpidctl tune`:
#   control/gains/tuned/ID.toml   the paper's objective (ITSE of tracking), all eight controllers
#   control/gains/robust/ID.toml  worst ratio to the paper over the 5 scenarios, 4 FO structures,
#                                started from the tuned set (--init tuned)
# Usage: scripts/tune-shipped.sh [tuned|robust|all]   (a full `all` takes about an hour on 2 cores)
# The seeds and settings are recorded in each file; the result does not depend on the thread count.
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
      --objective tracking --out "control/gains/tuned/$c.toml" --history "control/gains/tuned/$c.history.csv" --quiet
  done
fi
if [[ $what == robust || $what == all ]]; then
  for c in fofpd-fopid tb-fofpid ob-fofpid fofpd-i; do
    $ctl tune --controller "$c" --players 40 --teams 5 --fixtures 30 --seed 1 --bounds signs \
      --init tuned --objective worst-ratio:all --out "control/gains/robust/$c.toml" --history "control/gains/robust/$c.history.csv" --quiet
  done
fi
