#!/usr/bin/env bash
# Side by side on one core: fofpidctl's 10 s `tracking` runs of fofpd-fopid (one by one, and in
# SIMD batches) against an independent Python + numba implementation of the same loop
# (scripts/reference/arm_numba.py), and the ratio of runs per core-second.
#
#   scripts/compare-reference.sh [RUNS]     (default 64; needs python3-numba: apt-get install python3-numba)
#
# Both sides run pinned to CPU 0 with the shipped tuned gains; the ITSEs are printed so that
# you can see both compute the same thing (they agree to ~1e-13 relative: numba uses the
# platform's libm, fofpidctl its own sin_cos).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-64}
cargo build --release -q -p fofpidctl
ctl=target/release/fofpidctl
gains=control/gains/tuned/fofpd-fopid.toml
py=${PYTHON:-python3}
if ! "$py" -c 'import numba' 2>/dev/null; then
  if /usr/bin/python3 -c 'import numba' 2>/dev/null; then py=/usr/bin/python3; else
    echo "numba is not installed: apt-get install python3-numba (or set PYTHON)" >&2; exit 2; fi
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sweep() { # $1 = --lanes value; prints runs/s
  taskset -c 0 "$ctl" sweep --controllers fofpd-fopid --gains "$gains" --param payload --from 0 --to 0 \
    --points "$runs" --threads 1 --lanes "$1" --no-plot --quiet --out "$tmp/s-$1" >"$tmp/$1.txt"
  sed -n 's/.* \([0-9.]*\) runs\/s.*/\1/p' "$tmp/$1.txt"
}
scalar=$(sweep scalar)
batch=$(sweep auto)
itse=$(sed -n '2p' "$tmp/s-auto.csv" | cut -d, -f5)
ref=$(taskset -c 0 "$py" scripts/reference/arm_numba.py "$gains" "$runs")
refrate=$(sed -n 's/.*runs\/s \([0-9.]*\).*/\1/p' <<<"$ref")
echo "fofpidctl scalar: $scalar runs/s"
echo "fofpidctl batch:  $batch runs/s  ($(sed -n 's/.*controllers, \(.*\)) in .*/\1/p' "$tmp/auto.txt")), ITSE $itse"
echo "$ref"
awk -v s="$scalar" -v b="$batch" -v r="$refrate" 'BEGIN { printf "ratio (runs per core-second, against numba): scalar %.1fx, batch %.1fx\n", s / r, b / r }'
