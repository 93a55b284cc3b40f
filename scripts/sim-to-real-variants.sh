#!/usr/bin/env bash
# The README's "Controllers that survive real sensors" figures that are not in the sim-to-real
# table: the shipped `hardware` sets on one-change variants of the plant files, with the
# derivative filter's cut-off lowered, the sets tuned without a delay margin
# (docs/gains/hardware-no-margin/, their commands in their [tuning] records), and the sets with
# their friction compensation taken out, on the ideal arm (which has no friction) and on the
# realistic plant.
# Usage: scripts/sim-to-real-variants.sh [BIN_DIR]   (default target/release; about 10 s)
set -euo pipefail
cd "$(dirname "$0")/.."
ctl=${1:-target/release}/fofpidctl
w=$(mktemp -d)
trap 'rm -rf "$w"' EXIT
r=deploy/plants/realistic.toml
c=deploy/plants/coarse.toml
sed 's/^delay_samples = 1/delay_samples = 2/' $r >"$w/realistic-delay2.toml"
sed 's/^delay_samples = 1/delay_samples = 3/' $r >"$w/realistic-delay3.toml"
sed -e 's/^counts_per_rev = 4096/counts_per_rev = 2048/' -e 's/^position_noise_rad = 1e-4/position_noise_rad = 2e-4/' \
  $r >"$w/realistic-coarse-sensors.toml"
sed 's/^lag_ms = 2/lag_ms = 3/' $r >"$w/realistic-lag3.toml"
ratio() { # CONTROLLER GAINS PLANT -> "measured/floor"
  "$ctl" simulate --controller "$1" --gains "$2" --plant "$3" --json |
    python3 -c 'import json,sys; f=json.load(sys.stdin)["plant_figures"]; print("%.2fx the floor (floor %.3e)" % (f["measured_over_floor"], f["sensor_floor"]))'
}
echo "# the plant files' seeds; one change at a time"
for v in realistic-delay2 realistic-delay3 realistic-coarse-sensors realistic-lag3; do
  for id in fofpd-fopid ob-fofpid; do
    echo "$v  $id hardware: $(ratio $id hardware "$w/$v.toml")"
    echo "$v  $id no margin: $(ratio $id docs/gains/hardware-no-margin/$id.toml "$w/$v.toml")"
  done
done
echo "# fofpd-fopid hardware with its derivative cut-off lowered, on $r"
for cut in 1500 800 400; do
  sed "s/^derivative_cutoff_rad_s = .*/derivative_cutoff_rad_s = $cut.0/" control/gains/hardware/fofpd-fopid.toml >"$w/cut.toml"
  echo "cut-off $cut rad/s: $(ratio fofpd-fopid "$w/cut.toml" $r)"
done
echo "# the sets tuned without a delay margin, seeds 101-110"
"$ctl" sim-to-real --gains nomargin=docs/gains/hardware-no-margin --plant $r --plant $c --out "$w/s2r" |
  grep -E '^\| (controller|sensor|fofpd-fopid|ob-fofpid|tb-fofpid) '
echo "# the hardware sets without their friction compensation (both keys taken out)"
for id in fofpd-i ob-fofpid tb-fofpid fofpd-fopid; do
  grep -v '^friction_' control/gains/hardware/$id.toml >"$w/nofc.toml"
  ideal=$("$ctl" simulate --controller $id --gains "$w/nofc.toml" --json | python3 -c 'import json,sys; print("%.3e" % json.load(sys.stdin)["itse"])')
  echo "$id without compensation: ideal ITSE $ideal; realistic $(ratio $id "$w/nofc.toml" $r)"
done
