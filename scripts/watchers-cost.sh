#!/usr/bin/env bash
# What watchers cost the 1 kHz cycle: alternating 10 s real-time runs (free coupling, timer
# trigger) of a hand-started fofpidd and plant-sim, without watchers and with `top`,
# `exporter`, `record` and `foxglove` attached (and a Foxglove client subscribed to every
# channel, scripts/foxglove-client.py, when Python's `websockets` is installed), PAIRS of
# each (default 3). Prints, per run and
# as medians: the daemon's wake-up latency p99 and max, overruns, lost samples and the verdict,
# and the watcher processes' own CPU time (user + system, from their start to the run's end;
# with WATCH=ros2 the bridge's, not the Python peer's).
#
#   cargo build --release && scripts/watchers-cost.sh [PAIRS]
#
# BIN=DIR takes the binaries from DIR (default target/release). The deadlines are the ones
# fofpidctl's own systems use (100 ms): this measures the watchers, not the machine's tail.
# WATCH=ros2 attaches the ROS 2 bridge instead (fofpid-ros2 --every 1, built with
# `cargo build --release --features fofpid-ros2/dds`) with an independent ROS 2 peer reading
# /joint_states (ros2/tests/ros2_peer.py, Python `cyclonedds`), both in a network namespace
# of their own (root).
set -euo pipefail
pairs=${1:-3}
[[ $pairs =~ ^[0-9]+$ ]] && (( pairs >= 1 && pairs <= 100 )) || { echo "PAIRS must be 1-100" >&2; exit 2; }
bin=${BIN:-target/release}
ns=wcost-$$
work=$(mktemp -d)
pids=()
watch=${WATCH:-all}
[[ $watch == all || $watch == ros2 ]] || { echo "WATCH must be all or ros2" >&2; exit 2; }
netns=""
cleanup() {
    for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    [[ -n $netns ]] && ip netns del "$netns" 2>/dev/null
    rm -rf "$work"
}
trap cleanup EXIT
"$bin/plant-sim" --namespace "$ns" --torque-ms 100 2>"$work/plant.log" & pids+=($!)
"$bin/fofpidd" --namespace "$ns" --state-periods 100 2>"$work/daemon.log" & pids+=($!)
for _ in $(seq 100); do
    "$bin/fofpidctl" status --namespace "$ns" >/dev/null 2>&1 && break
    sleep 0.1
done
# exec: in the background, $! is then fofpidctl itself, not a subshell that ignores SIGINT.
ctl() { exec "$bin/fofpidctl" "$@" --namespace "$ns"; }
for i in $(seq "$pairs"); do
    for mode in none watchers; do
        w=()
        if [[ $mode == watchers && $watch == ros2 ]]; then
            if [[ -z $netns ]]; then
                netns=fofpid-cost-$$
                ip netns add "$netns"
                ip netns exec "$netns" ip link set lo up
                ip netns exec "$netns" ip link set lo multicast on
            fi
            # `ip netns exec` execs the program: $! is the bridge (or the peer) itself.
            ip netns exec "$netns" "$bin/fofpid-ros2" --namespace "$ns" --every 1 \
                --fofpidctl "$bin/fofpidctl" 2>"$work/bridge-$i.log" & w+=($!)
            ip netns exec "$netns" python3 "$(dirname "$0")/../ros2/tests/ros2_peer.py" \
                --out "$work/peer-$i.json" --quiet-end 3 --limit 40 2>"$work/peer-$i.out" &
            peer=$!
            sleep 2
        elif [[ $mode == watchers ]]; then
            (ctl top --plain >/dev/null 2>&1) & w+=($!)
            (ctl exporter --listen 127.0.0.1:0 >/dev/null 2>&1) & w+=($!)
            (ctl record --out "$work/rec-$i.mcap" >"$work/rec-$i.out" 2>&1) & w+=($!)
            (ctl foxglove --listen 127.0.0.1:0 >"$work/fox-$i.out" 2>/dev/null) & w+=($!)
            sleep 2
            # A Foxglove client on every channel, as the app would be, if Python's
            # `websockets` is there (pip install websockets).
            port=$(sed -n 's/^serving Foxglove at ws:\/\/127.0.0.1:\([0-9]*\).*/\1/p' "$work/fox-$i.out")
            if [[ -n $port ]] && python3 -c 'import websockets' 2>/dev/null; then
                python3 "$(dirname "$0")/foxglove-client.py" "ws://127.0.0.1:$port" 60 >"$work/client-$i.out" 2>&1 &
                w+=($!)
            elif (( i == 1 )); then
                echo "  (no Foxglove client: pip install websockets to connect one)"
            fi
        fi
        (ctl run --controller fofpd-fopid --sync free --json >"$work/$mode-$i.json" 2>"$work/$mode-$i.err") || true
        # The watchers' own CPU time since they started (user + system, from /proc), before
        # they are stopped: what they cost the machine beside the cycle.
        ticks=0
        for p in "${w[@]}"; do
            # Fields 14 and 15 (utime, stime), counted after the `(comm)` field's closing paren.
            st=($(sed 's/^.*) //' "/proc/$p/stat" 2>/dev/null)) || continue
            (( ${#st[@]} > 12 )) || continue
            ticks=$((ticks + st[11] + st[12]))
        done
        echo "$ticks $(getconf CLK_TCK)" >"$work/cpu-$mode-$i.txt"
        for p in "${w[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
        for p in "${w[@]}"; do wait "$p" 2>/dev/null || true; done
        if [[ $mode == watchers && $watch == ros2 ]]; then
            wait "$peer" 2>/dev/null || true
            sed 's/^/  ROS 2 /' "$work/peer-$i.out"
        elif [[ $mode == watchers ]]; then
            sed -n 's/^recorded [^:]*: /  record: /p' "$work/rec-$i.out"
            [[ -s $work/client-$i.out ]] && sed 's/^/  foxglove client received: /' "$work/client-$i.out"
        fi
    done
done
python3 - "$work" "$pairs" <<'PY'
import json, statistics, sys
work, pairs = sys.argv[1], int(sys.argv[2])
rows = {"none": [], "watchers": []}
for mode in rows:
    for i in range(1, pairs + 1):
        try:
            v = json.load(open(f"{work}/{mode}-{i}.json"))
        except Exception:
            print(f"{mode} run {i}: no result:", open(f"{work}/{mode}-{i}.err").read()[-300:])
            continue
        t = v["timing"]
        ticks, hz = map(int, open(f"{work}/cpu-{mode}-{i}.txt").read().split())
        r = (t["wake_latency"]["p99_us"], t["wake_latency"]["max_us"], t["overruns"], t["missing_samples"], v["valid"], ticks / hz)
        rows[mode].append(r)
        cpu = f"  watchers' CPU {r[5]:.2f} s" if mode == "watchers" else ""
        print(f"{mode:9} run {i}: wake p99 {r[0]:8.1f} µs  max {r[1]:8.1f} µs  overruns {r[2]}  lost samples {r[3]}  valid {r[4]}{cpu}")
for mode, rs in rows.items():
    if rs:
        med = statistics.median(r[0] for r in rs)
        cpu = f", watchers' CPU median {statistics.median(r[5] for r in rs):.2f} s" if mode == "watchers" else ""
        print(f"{mode:9} median wake p99 {med:.1f} µs, overruns {sum(r[2] for r in rs)}, lost samples {sum(r[3] for r in rs)}, valid {sum(r[4] for r in rs)}/{len(rs)}{cpu}")
a, b = rows["none"], rows["watchers"]
if a and b:
    ma, mb = statistics.median(r[0] for r in a), statistics.median(r[0] for r in b)
    print(f"with watchers / without: wake p99 {mb / ma:.3f}")
PY
