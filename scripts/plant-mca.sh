#!/usr/bin/env bash
# Where the plant's time goes, from the machine code: the longest straight-line block of a
# plant kernel (one model evaluation: three sin_cos, D(q), P + R + G, the LDLᵀ solve) as the
# build compiled it, counted and fed to llvm-mca for the CPUs this project runs on. Prints,
# per CPU model, the cycles llvm-mca predicts per evaluation (the block repeated, as RK4's
# stages repeat it) and the block's resource bound (what the execution units alone would
# allow): far apart means the evaluation waits on its dependency chain, not on the units.
#
#   cargo build --release && scripts/plant-mca.sh [KERNEL]
#
# KERNEL is a module of engine::kernels: avx2_x4 (default, the path AVX2 CPUs take),
# avx2_x8, portable_x4, avx512_x8. BIN=FILE takes the code from FILE (default
# target/release/fofpidctl). CPUS="znver1 znver3" by default (first- and third-generation
# EPYC); any -mcpu llvm-mca knows. Needs llvm-objdump and llvm-mca (Debian's `llvm`).
# LLVM 14's znver1 model puts every vector add on FP pipe 0 and counts a 256-bit operation
# as one (Zen 1: adds on pipes 2 and 3, each 256-bit operation two): the script probes the
# model for both faults and, finding them, prints its znver1 line with that caveat.
set -euo pipefail
kernel=${1:-avx2_x4}
case $kernel in
    avx2_x4 | portable_x4) lanes=4 ;;
    avx2_x8 | avx512_x8) lanes=8 ;;
    *) echo "KERNEL must be avx2_x4, avx2_x8, portable_x4 or avx512_x8" >&2; exit 2 ;;
esac
bin=${BIN:-target/release/fofpidctl}
cpus=${CPUS:-znver1 znver3}
for tool in llvm-objdump llvm-mca nm; do
    command -v "$tool" > /dev/null || { echo "plant-mca: $tool not found (Debian: apt-get install llvm)" >&2; exit 2; }
done
[[ -f $bin ]] || { echo "plant-mca: $bin not found; build first (cargo build --release)" >&2; exit 2; }
sym=$(nm "$bin" | awk -v k="${#kernel}$kernel" '$3 ~ "7kernels" k "5plant" && !s {s = $3} END {print s}')
[[ -n $sym ]] || { echo "plant-mca: no engine::kernels::$kernel::plant in $bin" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
llvm-objdump -d --no-show-raw-insn --no-leading-addr --disassemble-symbols="$sym" "$bin" |
    sed 's/#.*//; s/<[^>]*>//' > "$work/all.s"
# The longest run of instructions with no jump or call in it: the model evaluation, which
# RK4's four stages call from one place.
awk '
    /^[[:space:]]*$/ || /^[0-9a-f]+ / || /Disassembly/ || /file format/ { next }
    /^[[:space:]]+(j[a-z]+|call|ret)[[:space:]]/ || /^[[:space:]]+ret/ {
        if (n > best) { best = n; out = cur }
        n = 0; cur = ""; next
    }
    { n++; cur = cur $0 "\n" }
    END { if (n > best) { out = cur }; printf "%s", out }
' "$work/all.s" > "$work/block.s"
count() { grep -cE "$1" "$work/block.s" || true; }
echo "engine::kernels::$kernel::plant, its longest straight-line block ($bin):"
echo "  $(wc -l < "$work/block.s") instructions: $(count 'vmulpd|mulpd') multiplies," \
    "$(count 'v?(add|sub)pd') adds/subtracts, $(count 'v?divpd') divisions," \
    "$(count 'blendv|vblend') blends, $(count '\(%r[sb]p\)|\(%r[sb]p,') stack accesses"
for cpu in $cpus; do
    # llvm-mca refuses a block with instructions its model of `cpu` lacks (Debian's LLVM 14
    # knows no AMD CPU with AVX-512): say so rather than print a count of nothing.
    if ! llvm-mca -mcpu="$cpu" -iterations=200 "$work/block.s" > "$work/mca.txt" 2> "$work/mca.err"; then
        echo "  $cpu: llvm-mca cannot model this block ($(grep -m1 -o 'error: .*' "$work/mca.err" || echo 'it failed'))"
        continue
    fi
    awk -v cpu="$cpu" -v lanes="$lanes" '
        /^Total Cycles:/ { cycles = $3 }
        /^Iterations:/ { it = $2 }
        /^Block RThroughput:/ { bound = $3 }
        END { printf "  %-8s %6.1f cycles per evaluation of %d lanes (%.1f a lane; llvm-mca), resource bound %6.1f\n", cpu, cycles / it, lanes, cycles / it / lanes, bound }' "$work/mca.txt"
    # Said where it is read, if this LLVM's model has the faults LLVM 14's has: four
    # independent 128-bit adds take 2 cycles on Zen 1 (two adders), four 256-bit multiplies 4
    # (two 128-bit multipliers, each operation two).
    if [[ $cpu == znver1 ]]; then
        probe() { printf "$1 %%${2}1, %%${2}2, %%${2}%d\n" 0 3 4 5 > "$work/probe.s"
            llvm-mca -mcpu=znver1 -iterations=100 "$work/probe.s" 2> /dev/null | awk '/^Block RThroughput:/ {print $3}'; }
        faults=""
        [[ $(probe vaddpd xmm) == 2.0 ]] || faults="every add on one pipe, where Zen 1 adds on two (pipes 2 and 3)"
        [[ $(probe vmulpd ymm) == 4.0 ]] || faults="${faults:+$faults; }a 256-bit operation as one, where Zen 1 runs two 128-bit ones"
        [[ -z $faults ]] || echo "  (znver1 as this llvm-mca models it: $faults. The model's figures, not Zen 1's)"
    fi
done
