#!/usr/bin/env bash
# The fuzz targets (fuzz/, cargo-fuzz on the nightly toolchain with libFuzzer).
#   scripts/fuzz.sh seeds              # (re)write fuzz/seeds/ from real messages and files
#   scripts/fuzz.sh run TARGET [SECS]  # fuzz one target (default 600 s) from its seeds
#   scripts/fuzz.sh all [SECS]         # every target in turn, a summary line each
# Needs `cargo install cargo-fuzz` and `rustup toolchain install nightly`. The working corpus
# grows under target/fuzz-corpus/TARGET (not committed); a crash is saved as
# fuzz/artifacts/TARGET/crash-*: copy it to fuzz/regressions/TARGET/ and the normal test
# suite (tests/tests/fuzz_inputs.rs) runs it from then on.
set -euo pipefail
cd "$(dirname "$0")/.."
targets="control_messages payloads files recording sweep_shards"
seeds() {
  cargo run --release -q -p e2e-tests --bin fuzz_seeds -- fuzz/seeds
  # Two real shards of a small sweep, alone and joined by the target's separator (0x1e).
  local w
  w=$(mktemp -d)
  for i in 0 1; do
    target/release/fofpidctl sweep --param payload --from 0 --to 1 --points 4 \
      --controllers fofpd-fopid,ob-fofpid --shard $i/2 --out "$w/shard$i" --no-plot --quiet >/dev/null
  done
  mkdir -p fuzz/seeds/sweep_shards
  cp "$w/shard0.json" "$w/shard1.json" fuzz/seeds/sweep_shards/
  { cat "$w/shard0.json"; printf '\036'; cat "$w/shard1.json"; } >fuzz/seeds/sweep_shards/both
  rm -rf "$w"
}
run() { # TARGET SECS
  local t=$1 secs=${2:-600} corpus=target/fuzz-corpus/$1
  mkdir -p "$corpus"
  cp -n fuzz/seeds/"$t"/* "$corpus"/ 2>/dev/null || true
  # -rss_limit_mb / -malloc_limit_mb: an input that makes a decoder allocate without bound
  # is a failure too.
  cargo +nightly fuzz run --fuzz-dir fuzz "$t" "$corpus" -- \
    -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=1024 -max_len=65536 \
    -print_final_stats=1 2>&1 | tee "target/fuzz-$t.log" |
    grep -E "^(#[0-9]+ +DONE|stat::|==[0-9]+==|SUMMARY|artifact_prefix|Test unit written)" || true
  echo "$t: corpus $(ls "$corpus" | wc -l) inputs; crashes $(ls fuzz/artifacts/"$t" 2>/dev/null | wc -l)"
}
case "${1:-}" in
  seeds) seeds ;;
  run) run "$2" "${3:-600}" ;;
  all) for t in $targets; do run "$t" "${2:-600}"; done ;;
  *) sed -n 2,9p "$0"; exit 2 ;;
esac
