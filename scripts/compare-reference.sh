#!/usr/bin/env bash
# Side by side on one core: fofpidctl's 10 s `tracking` runs of fofpd-fopid (one by one, and in
# SIMD batches) against an independent Python + numba implementation of the same loop
# (scripts/reference/arm_numba.py), and the ratio of runs per core-second.
#
#   scripts/compare-reference.sh [RUNS]     (default 64; needs python3-numba: apt-get install python3-numba)
#
# Both sides run pinned to CPU 0 with the shipped tuned gains; the ITSEs are printed so that
# you can see both compute the same thing (they agree to ~1e-13 relative: numba uses the
# platform's libm, fofpidctl its own sin_cos). ROUNDS=N (1-20, default 3) runs the three
# measurements N times in turn (scalar, batch, numba, scalar, ...), so that a slow minute on a
# shared machine weighs on both sides, and prints each round and the ratio of the medians.
# The batch side runs 6 × RUNS (BATCH_TIMES=K, 1-20, changes the 6) so that each measurement
# lasts about as long as the others (3-5 s): 64 batched runs take 0.6 s, short enough that one
# burst of a shared host's noise moved a round by up to 1.7x (60-103 runs/s within two minutes
# on 2026-12-24, numba steady at 14-15), where a sample as long as numba's averages the noise
# as numba's does. Runs per core-second are compared either way.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-64}
rounds=${ROUNDS:-3}
times=${BATCH_TIMES:-6}
source scripts/measure.sh
in_range RUNS "$runs" 1 10000
in_range ROUNDS "$rounds" 1 20
in_range BATCH_TIMES "$times" 1 20
cargo build --release -q
ctl=target/release/fofpidctl
gains=control/gains/tuned/fofpd-fopid.toml
py=${PYTHON:-python3}
if ! "$py" -c 'import numba' 2>/dev/null; then
  if /usr/bin/python3 -c 'import numba' 2>/dev/null; then py=/usr/bin/python3; else
    echo "numba is not installed: apt-get install python3-numba (or set PYTHON)" >&2; exit 2; fi
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sweep() { # $1 = --lanes value, $2 = runs; prints runs/s
  taskset -c 0 "$ctl" sweep --controllers fofpd-fopid --gains "$gains" --param payload --from 0 --to 0 \
    --points "$2" --threads 1 --lanes "$1" --no-plot --quiet --out "$tmp/s-$1" >"$tmp/$1.txt"
  sed -n 's/.* \([0-9.]*\) runs\/s.*/\1/p' "$tmp/$1.txt"
}
scalars="" batches="" refs="" sratios="" bratios=""
for ((r = 1; r <= rounds; r++)); do
  scalar=$(sweep scalar "$runs")
  batch=$(sweep auto $((runs * times)))
  ref=$(taskset -c 0 "$py" scripts/reference/arm_numba.py "$gains" "$runs")
  refrate=$(sed -n 's/.*runs\/s \([0-9.]*\).*/\1/p' <<<"$ref")
  ratios=$(awk -v s="$scalar" -v b="$batch" -v r="$refrate" 'BEGIN { printf "%.2f %.2f", s / r, b / r }')
  echo "round $r: fofpidctl scalar $scalar runs/s, batch $batch runs/s; numba $refrate runs/s: scalar ${ratios% *}x, batch ${ratios#* }x"
  scalars+=" $scalar" batches+=" $batch" refs+=" $refrate" sratios+=" ${ratios% *}" bratios+=" ${ratios#* }"
done
itse=$(sed -n '2p' "$tmp/s-auto.csv" | cut -d, -f5)
echo "fofpidctl scalar: $(median <<<"$scalars") runs/s (median of $rounds)"
echo "fofpidctl batch:  $(median <<<"$batches") runs/s (median; $((runs * times)) runs a round; $(sed -n 's/.*controllers, \(.*\)) in .*/\1/p' "$tmp/auto.txt")), ITSE $itse"
echo "$ref"
echo "numba: $(median <<<"$refs") runs/s (median of $rounds)"
echo "ratio (runs per core-second, against numba; the median of the rounds' ratios): scalar $(median <<<"$sratios")x, batch $(median <<<"$bratios")x"
