#!/usr/bin/env bash
# Issue 17's speed targets on this machine, each measured by the command the README gives for
# it, and a table of what was measured against each target, headed by the CPU.
#
#   scripts/targets.sh [STEP...]      (default: every step, in this order)
#   scripts/targets.sh --dry-run [STEP...]   (what each step would run)
#   scripts/targets.sh --help                 (this text)
#
# Steps:
#   build    a fresh clone of HEAD: `cargo build --release` (≤ 4 min), then `fofpidctl demo`
#            (its verdict), as the README's first line
#   tests    after that build, in the same clone: `cargo test --workspace --release` (≤ 4 min)
#            (implies build)
#   ci       another fresh clone: `CI=true .ci/run` (≤ 10 min)
#   compare  `scripts/compare-reference.sh 64` (≥ 6×, ≥ 10× with AVX-512; needs python3-numba)
#   tune     `fofpidctl tune --controller fofpd-fopid` (≤ 60 s wall)
#   plant    `TUNE=1 scripts/speedup-since.sh`: the --plant sweep and tune against f5b5e30
#            (≥ 4× each; builds f5b5e30 once, about 10 minutes). PLANT_TUNE=0 leaves out
#            its tune.
# The settings of the scripts it calls pass through: ROUNDS (compare-reference's and
# speedup-since's rounds), POINTS, CPU, BASE_BIN, NEW_BIN, TUNE_ROUNDS (speedup-since's).
#
# Before each step it waits, up to SETTLE_S seconds (0-600, default 120), for the machine to
# be 90 % idle, and says how idle it was.
# The fresh clones are of HEAD (committed work only) in a new temporary directory, removed at
# the end; each step's whole output is kept in a log directory whose path is printed. Nothing
# here is a timed test: run it on an otherwise idle machine (each step prints the load).
# Exit status: 0 if every step ran (met or not), 1 if one failed, 2 for bad arguments.
set -uo pipefail
cd "$(dirname "$0")/.." || exit 2
root=$PWD
all=(build tests ci compare tune plant)
dry=0
if [[ ${1:-} == -h || ${1:-} == --help ]]; then
  sed -n '2,/^set -uo pipefail$/p' "$0" | sed '$d; s/^# \{0,1\}//'
  exit 0
fi
if [[ ${1:-} == --dry-run ]]; then dry=1; shift; fi
steps=("$@")
((${#steps[@]})) || steps=("${all[@]}")
for s in "${steps[@]}"; do
  [[ " ${all[*]} " == *" $s "* ]] || { echo "unknown step '$s': the steps are ${all[*]}" >&2; exit 2; }
done
want() { [[ " ${steps[*]} " == *" $1 "* ]]; }
want tests && ! want build && steps=(build "${steps[@]}")
source scripts/measure.sh
settle_s=${SETTLE_S:-120}
in_range SETTLE_S "$settle_s" 0 600
plant_tune=${PLANT_TUNE:-1}
[[ $plant_tune == 0 || $plant_tune == 1 ]] || { echo "PLANT_TUNE must be 0 or 1 (got '$plant_tune')" >&2; exit 2; }
avx512=$(grep -c avx512f /proc/cpuinfo || true)
compare_target=6
base=${BASE_BIN:-f5b5e30}
((avx512 > 0)) && compare_target=10

declare -A cmd=(
  [build]="git clone HEAD; /usr/bin/time cargo build --release; target/release/fofpidctl demo"
  [tests]="/usr/bin/time cargo test --workspace --release (in the build's clone)"
  [ci]="git clone HEAD; CI=true .ci/run"
  [compare]="scripts/compare-reference.sh 64"
  [tune]="/usr/bin/time target/release/fofpidctl tune --controller fofpd-fopid"
  [plant]="TUNE=$plant_tune scripts/speedup-since.sh"
)
if ((dry)); then
  for s in "${all[@]}"; do want "$s" && echo "$s: ${cmd[$s]}"; done
  exit 0
fi

logs=$(mktemp -d "${TMPDIR:-/tmp}/fofpid-targets.XXXXXX")
work=$(mktemp -d "${TMPDIR:-/tmp}/fofpid-targets-clones.XXXXXX")
trap 'rm -rf "$work"' EXIT
head=$(git rev-parse --short HEAD)
! { want build || want ci; } || [[ -z $(git status --porcelain --untracked-files=no) ]] ||
  echo "note: the tree has uncommitted changes; the fresh clones measure HEAD ($head) without them" >&2
cpu_name=$(grep -m1 '^model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
family=$(grep -m1 '^cpu family' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')
model=$(grep -m1 -E '^model\s' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')
echo "CPU: $cpu_name, family $family model $model, $(nproc) CPUs, AVX-512: $( ((avx512)) && echo yes || echo no); HEAD $head; $(date -u '+%Y-%m-%d %H:%M UTC')"
echo "logs: $logs"

rows=() failed=0
# row TARGET MEASURED VERDICT
row() { rows+=("| $1 | $2 | $3 |"); echo "  -> $1: $2 ($3)"; }
# timed LOG COMMAND...: runs it with its output in LOG and /usr/bin/time's "wall user sys" in
# LOG.time; returns its status.
timed() {
  local log=$1
  shift
  /usr/bin/time -f '%e %U %S' -o "$log.time" "$@" >"$log" 2>&1
}
mmss() { awk -v s="$1" 'BEGIN { printf "%d min %02d s", s / 60, s % 60 }'; }
le() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a <= b) }'; }
ge() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a >= b) }'; }
verdict() { if "$@"; then echo met; else echo "not met"; fi; }
# The share of CPU time idle over the next 3 s, in percent (from /proc/stat's first line).
idle_pct() {
  local a b
  read -ra a < <(head -1 /proc/stat)
  sleep 3
  read -ra b < <(head -1 /proc/stat)
  local ta tb
  ta=$(IFS=+; echo "${a[*]:1}") tb=$(IFS=+; echo "${b[*]:1}")
  awk -v i=$((b[4] + b[5] - a[4] - a[5])) -v t=$(((tb) - (ta))) \
    'BEGIN { printf "%d", t ? 100 * i / t : 100 }'
}
# Waits, up to SETTLE_S seconds, for the machine to be at least 90 % idle (what the step
# before left running winds down: a CI run's daemons, a build's last links), then says how
# idle it was.
settle() {
  local t0=$SECONDS idle
  ((settle_s)) || { echo "not waited for an idle machine (SETTLE_S=0)"; return; }
  while idle=$(idle_pct) && ((idle < 90 && SECONDS - t0 < settle_s)); do :; done
  echo "$idle % idle after $((SECONDS - t0)) s of waiting (load $(cut -d' ' -f1-3 /proc/loadavg))"
}
begin() { echo "== $1: ${cmd[$1]}; $(settle)"; }
fail() { row "$1" "failed: see $2" "not measured"; failed=1; }
tests_of() { grep -E '^test result' "$1" | awk '{p += $4; f += $6} END {printf "%d passed, %d failed", p, f}'; }

if want build; then
  begin build
  name="clean \`cargo build --release\` ≤ 4 min"
  git clone -q "$root" "$work/first"
  if (cd "$work/first" && timed "$logs/build.log" cargo build --release); then
    read -r wall user _ <"$logs/build.log.time"
    row "$name" "$(mmss "$wall") ($user s user)" "$(verdict le "$wall" 240)"
    if (cd "$work/first" && timed "$logs/demo.log" target/release/fofpidctl demo); then
      v=$(sed -n 's/.*verdict: \([A-Z_-]*\).*/\1/p' "$logs/demo.log" | tail -1)
      row "the demo after it" "${v:-no verdict}" "$([[ $v == VALID ]] && echo met || echo "not met")"
    else
      fail "the demo after it" "$logs/demo.log"
    fi
  else
    fail "$name" "$logs/build.log"
  fi
fi
if want tests; then
  begin tests
  name="\`cargo test --workspace --release\` after it ≤ 4 min"
  if [[ -x $work/first/target/release/fofpidctl ]] &&
    (cd "$work/first" && timed "$logs/tests.log" cargo test --workspace --release); then
    read -r wall _ <"$logs/tests.log.time"
    row "$name" "$(mmss "$wall"), $(tests_of "$logs/tests.log")" "$(verdict le "$wall" 240)"
  else
    fail "$name" "$logs/tests.log"
  fi
fi
rm -rf "$work/first"
if want ci; then
  begin ci
  name="fresh-clone \`CI=true .ci/run\` ≤ 10 min"
  git clone -q "$root" "$work/ci"
  if (cd "$work/ci" && timed "$logs/ci.log" env CI=true .ci/run); then
    read -r wall _ <"$logs/ci.log.time"
    row "$name" "$(mmss "$wall"), $(tests_of "$logs/ci.log")" "$(verdict le "$wall" 600)"
    grep '^\.ci/run:' "$logs/ci.log" | sed 's/^/     /'
  else
    fail "$name" "$logs/ci.log"
  fi
  rm -rf "$work/ci"
fi
if want compare; then
  begin compare
  name="\`compare-reference.sh 64\` ≥ ${compare_target}×"
  if timed "$logs/compare.log" scripts/compare-reference.sh 64; then
    r=$(sed -n 's/^ratio .*: scalar \([0-9.]*\)x, batch \([0-9.]*\)x$/\2 \1/p' "$logs/compare.log")
    if [[ -n $r ]]; then
      row "$name" "batch ${r% *}×, scalar ${r#* }×" "$(verdict ge "${r% *}" "$compare_target")"
    else
      fail "$name" "$logs/compare.log (no ratio line)"
    fi
  else
    fail "$name" "$logs/compare.log"
  fi
fi
if want tune; then
  begin tune
  name="\`tune --controller fofpd-fopid\` ≤ 60 s"
  if cargo build --release -q >"$logs/tune-build.log" 2>&1 &&
    timed "$logs/tune.log" target/release/fofpidctl tune --controller fofpd-fopid --quiet --out "$work/tune.toml"; then
    read -r wall user _ <"$logs/tune.log.time"
    score=$(sed -n 's/^score = //p' "$work/tune.toml" 2>/dev/null)
    if [[ -n $score ]]; then
      row "$name" "$wall s wall ($user s user), score $score" "$(verdict le "$wall" 60)"
    else
      fail "$name" "$logs/tune.log (no score in its gain file)"
    fi
  else
    fail "$name" "$logs/tune.log"
  fi
fi
if want plant; then
  begin plant
  if timed "$logs/plant.log" env TUNE="$plant_tune" scripts/speedup-since.sh; then
    for what in sweep tune; do
      name="\`--plant\` $([[ $what == sweep ]] && echo "${POINTS:-64}-point sweep" || echo "default tune") ≥ 4× against $base"
      r=$(sed -n "s/^$what: base \([0-9.]*\) s, this tree \([0-9.]*\) s (medians of [0-9]*): \([0-9.]*\)x; the results the same$/\3 \2 \1/p" "$logs/plant.log")
      if [[ -n $r ]]; then
        read -r x t o <<<"$r"
        row "$name" "${x}× ($t s against $o s, the results the same)" "$(verdict ge "$x" 4)"
      elif [[ $what == tune && $plant_tune == 0 ]]; then
        row "$name" "left out (PLANT_TUNE=0)" "not measured"
      else
        fail "$name" "$logs/plant.log (no $what line)"
      fi
    done
  else
    fail "\`--plant\` sweep and tune ≥ 4× against $base" "$logs/plant.log"
  fi
fi

echo
echo "CPU: $cpu_name, family $family model $model, $(nproc) CPUs; HEAD $head; $(date -u '+%Y-%m-%d %H:%M UTC')"
echo
echo "| target | measured | verdict |"
echo "|---|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "logs: $logs"
exit "$failed"
