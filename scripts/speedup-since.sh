#!/usr/bin/env bash
# The hardware stand-in's offline runs (`--plant FILE`) against an older tree's: the same
# commands on the same machine, the two binaries alternated, the wall times' medians and their
# ratio, and a check that both give the same results.
#
#   scripts/speedup-since.sh [BASE]    (BASE: a commit; default f5b5e30, the tree issue 17 was
#                                       filed against, where --plant ran one run at a time, scalar)
#
# BASE's fofpidctl is built in a temporary git worktree into target/since-COMMIT (kept, as it
# takes about 10 minutes on 2 cores; remove it to build again); BASE_BIN=FILE uses that binary
# instead. This tree's is built with `cargo build --release` (NEW_BIN=FILE: that binary).
# - The sweep (always): `sweep --param payload --from 0 --to 0 --points POINTS` of fofpd-fopid
#   with the tuned gains on PLANT, one thread, pinned to CPU (default 0), ROUNDS times each
#   (1-20, default 5). Its CSV's columns that BASE writes must be the same, byte for byte.
# - The tuner (TUNE=1): the default `tune --controller fofpd-fopid --plant PLANT` (both cores),
#   TUNE_ROUNDS times each (1-5, default 2; BASE's took about 150 s a round here). The gain
#   files' score and gains must be the same.
# POINTS: 1-10000 (default 64); PLANT default deploy/plants/realistic.toml.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
base=${1:-f5b5e30}
rounds=${ROUNDS:-5}
tune_rounds=${TUNE_ROUNDS:-2}
points=${POINTS:-64}
cpu=${CPU:-0}
plant=${PLANT:-deploy/plants/realistic.toml}
source scripts/measure.sh
in_range ROUNDS "$rounds" 1 20
in_range TUNE_ROUNDS "$tune_rounds" 1 5
in_range POINTS "$points" 1 10000
in_range CPU "$cpu" 0 "$(($(nproc) - 1))"
[[ -f $plant ]] || { echo "PLANT: no file $plant" >&2; exit 2; }
if [[ -n ${BASE_BIN:-} ]]; then
  old=$BASE_BIN
  [[ -x $old ]] || { echo "BASE_BIN: $old is not an executable" >&2; exit 2; }
else
  sha=$(git rev-parse --verify --quiet "$base^{commit}") ||
    { echo "BASE: $base is not a commit of this repository" >&2; exit 2; }
  dir=target/since-${sha:0:12}
  old=$dir/release/fofpidctl
  if [[ ! -x $old ]]; then
    echo "building $base (${sha:0:12})'s fofpidctl into $dir (about 10 minutes on 2 cores)..." >&2
    src=$(mktemp -d)
    trap 'git worktree remove --force "$src/tree" 2>/dev/null; rm -rf "$src"' EXIT
    git worktree add --detach --quiet "$src/tree" "$sha"
    (cd "$src/tree" && CARGO_TARGET_DIR="$root/$dir" cargo build --release -q -p fofpidctl)
    git worktree remove --force "$src/tree"
    rm -rf "$src"
    trap - EXIT
  fi
fi
if [[ -n ${NEW_BIN:-} ]]; then
  new=$NEW_BIN
  [[ -x $new ]] || { echo "NEW_BIN: $new is not an executable" >&2; exit 2; }
else
  cargo build --release -q
  new=target/release/fofpidctl
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
seconds() { # command...: runs it, prints its wall time in seconds
  local t0 t1
  t0=$(date +%s%N)
  "$@" >/dev/null
  t1=$(date +%s%N)
  awk -v d=$((t1 - t0)) 'BEGIN { printf "%.3f", d / 1e9 }'
}
# The commands, each writing to PREFIX: the sweep's CSV, the tuner's gain file.
sweep() { # binary prefix
  taskset -c "$cpu" "$1" sweep --controllers fofpd-fopid --gains control/gains/tuned/fofpd-fopid.toml \
    --param payload --from 0 --to 0 --points "$points" --threads 1 --plant "$plant" \
    --no-plot --quiet --out "$2"
}
tune() { # binary prefix
  "$1" tune --controller fofpd-fopid --plant "$plant" --quiet --out "$2.toml"
}
# What must be the same, side `old` or `new`: the base's CSV columns (taken by name from this
# tree's CSV, which has more); the gain file's score and every joint's gains (from [L1] on).
sweep_view() {
  awk -F, 'NR == FNR { if (FNR == 1) for (i = 1; i <= NF; i++) want[$i] = 1; next }
    FNR == 1 { for (i = 1; i <= NF; i++) if ($i in want) keep[++n] = i }
    { line = $keep[1]; for (j = 2; j <= n; j++) line = line "," $keep[j]; print line }' \
    "$tmp/old.csv" "$tmp/$1.csv"
}
tune_view() { grep '^score = ' "$tmp/$1.toml"; sed -n '/^\[L1\]/,$p' "$tmp/$1.toml"; }
# alternate NAME ROUNDS: NAME on the base and on this tree in turn, ROUNDS times; stops, with
# the first differences, if NAME_view differs; prints the medians and their ratio.
alternate() {
  local name=$1 n=$2 r o t olds="" news=""
  for ((r = 1; r <= n; r++)); do
    o=$(seconds "$name" "$old" "$tmp/old")
    t=$(seconds "$name" "$new" "$tmp/new")
    echo "$name round $r: base $o s, this tree $t s"
    olds+=" $o" news+=" $t"
    if ! cmp -s <("${name}_view" old) <("${name}_view" new); then
      echo "$name: the results differ (< base, > this tree):" >&2
      diff <("${name}_view" old) <("${name}_view" new) | head -5 >&2 || true
      exit 1
    fi
  done
  o=$(median <<<"$olds") t=$(median <<<"$news")
  echo "$name: base $o s, this tree $t s (medians of $n): $(awk -v o="$o" -v t="$t" 'BEGIN { printf "%.2f", o / t }')x; the results the same"
}
echo "the $points-point sweep on $plant, one thread pinned to CPU $cpu (the base's CSV columns byte for byte in this tree's):"
alternate sweep "$rounds"
[[ ${TUNE:-0} == 1 ]] || exit 0
echo "the default tune --controller fofpd-fopid --plant $plant (both cores; the score and gains the same):"
alternate tune "$tune_rounds"
grep '^score = ' "$tmp/new.toml"
