#!/bin/bash
# Runs inside the booted container of scripts/systemd-e2e.sh, as a boot-time unit, from /src
# (the repository's deploy/ and README.md, the binaries in target/release). One JSON line per
# check to OUT/results.jsonl: {"check", "ok", "ms", "detail"}.
set -uo pipefail
out=${1:?usage: e2e-inside.sh OUT_DIR}
results="$out/results.jsonl"
: >"$results"

now_ms() { date +%s%3N; }
json_str() { printf '%s' "$1" | head -c 600 | sed -e 's/\\/\\\\/g' -e 's/"/\\"/g' | tr '\n\t' '  '; }
# result CHECK OK(0|1) MS DETAIL
result() {
  local ok=false ms=null
  [ "$2" = 1 ] && ok=true
  [ -n "$3" ] && ms=$3
  printf '{"check":"%s","ok":%s,"ms":%s,"detail":"%s"}\n' "$1" "$ok" "$ms" "$(json_str "$4")" >>"$results"
}
prop() { systemctl show "$1" -p "$2" --value; }
# wait_for SECONDS COMMAND...: polls every 20 ms until COMMAND succeeds; fails after SECONDS.
wait_for() {
  local end=$(($(now_ms) + $1 * 1000))
  shift
  until "$@"; do
    [ "$(now_ms)" -lt "$end" ] || return 1
    sleep 0.02
  done
}
restarted() { [ "$(prop fofpidd NRestarts)" = "$1" ] && [ "$(prop fofpidd ActiveState)" = active ] && [ "$(prop fofpidd MainPID)" != "$2" ] && [ "$(prop fofpidd MainPID)" != 0 ]; }
as_service() { sudo -u fofpid "$@"; }
valid_run() {
  local t o rc
  t=$(now_ms)
  o=$(as_service fofpidctl run --controller fofpd-fopid --gains tuned --pace asap --json 2>&1)
  rc=$?
  if [ $rc = 0 ] && printf '%s' "$o" | grep -q '"valid":true'; then
    result "$1" 1 $(($(now_ms) - t)) "VALID, exit 0, $(printf '%s' "$o" | grep -o '"itse":[^,]*')"
  else
    result "$1" 0 $(($(now_ms) - t)) "exit $rc: $(printf '%s' "$o" | tail -c 400)"
  fi
}

# 1. The README's install steps, as written (enable --now starts both units).
t=$(now_ms)
failed=""
n=0
while IFS= read -r line; do
  line=${line%%#*}
  [ -n "${line// /}" ] || continue
  n=$((n + 1))
  echo "+ $line" >>"$out/install.log"
  sh -c "$line" >>"$out/install.log" 2>&1 || failed="$failed [$line]"
done </src/install-steps.sh
if [ -z "$failed" ]; then
  result "README install steps" 1 $(($(now_ms) - t)) "$n commands, each exit 0"
else
  result "README install steps" 0 $(($(now_ms) - t)) "failed:$failed; $(tail -c 300 "$out/install.log")"
fi
# This 2-core VM's wake-up tail is ms long: the README's advice for shared machines.
sed -i 's/^state_periods = 3 /state_periods = 50 /' /etc/fofpid/fofpidd.toml
sed -i 's/^torque_ms = 3 /torque_ms = 50 /' /etc/fofpid/plant-sim.toml
systemctl stop fofpidd plant-sim

# 2. Start: Type=notify returns once READY is sent.
t=$(now_ms)
systemctl start plant-sim
t1=$(now_ms)
systemctl start fofpidd
t2=$(now_ms)
ok=0
[ "$(prop plant-sim ActiveState)" = active ] && [ "$(prop fofpidd ActiveState)" = active ] && ok=1
result "start plant-sim (READY)" $ok $((t1 - t)) "$(prop plant-sim StatusText)"
result "start fofpidd (READY)" $ok $((t2 - t1)) "$(prop fofpidd StatusText)"
st=$(prop fofpidd StatusText)
ok=0
grep -q 'cycle thread SCHED_' <<<"$st" && ok=1
result "STATUS line names the real-time set-up" $ok "" "$st"

# 3. status tells what the kernel has: the cycle thread's class and priority as ps shows them.
pid=$(prop fofpidd MainPID)
[ "${pid:-0}" -gt 1 ] || pid=1
row=$(ps -L -o cls=,rtprio=,comm= -p "$pid" | awk '$3 == "fofpidd-cycle"')
status=$(as_service fofpidctl status 2>&1)
said=$(grep -o 'cycle thread SCHED_[A-Z]* *[0-9]*' <<<"$status" | head -1)
cls=$(awk '{print $1}' <<<"$row")
prio=$(awk '{print $2}' <<<"$row")
ok=0
case "$cls" in
  FF) [ "$said" = "cycle thread SCHED_FIFO $prio" ] && ok=1 ;;
  RR) [ "$said" = "cycle thread SCHED_RR $prio" ] && ok=1 ;;
  TS) [ "$said" = "cycle thread SCHED_OTHER" ] && ok=1 ;;
esac
result "status = ps -L (cycle thread)" $ok "" "ps: $row; status: $said"
if grep -q 'DEGRADED' <<<"$status"; then
  ok=0
  grep -q 'refused: SCHED_FIFO 80 not in force: RLIMIT_RTPRIO' <<<"$status" && ok=1
  grep -q 'refused: memory not locked: .*RLIMIT_MEMLOCK' <<<"$status" || ok=0
  result "status names the limits that refused" $ok "" "$(grep -e 'real-time' -e 'refused' <<<"$status")"
fi
ppid=$(prop plant-sim MainPID)
[ "${ppid:-0}" -gt 1 ] || ppid=1
prow=$(ps -L -o cls=,rtprio=,comm= -p "$ppid" | head -1)
psaid=$(grep -o 'plant thread SCHED_[A-Z]* *[0-9]*' <<<"$status" | head -1)
result "status = ps -L (plant)" "$([ "$(awk '{print $1}' <<<"$prow")" = FF ] && [ "$psaid" = "plant thread SCHED_FIFO $(awk '{print $2}' <<<"$prow")" ] && echo 1 || echo 0)" "" "ps: $prow; status: $psaid"

# 4. A VALID run as the service user (through the sudoers drop-in's rule).
valid_run "VALID run as user fofpid"

# 5. The journal: warnings at priority warning, fields, one timestamp.
w=$(journalctl -u fofpidd -t fofpidd -p warning -o cat --no-pager)
result "journalctl -u fofpidd -p warning lists the daemon's warnings" "$([ -n "$w" ] && echo 1 || echo 0)" "" "$(head -3 <<<"$w")"
j=$(journalctl -u fofpidd -t fofpidd -o json --no-pager)
ok=0
grep -q '"RUN_ID"' <<<"$j" && grep -q '"CAUSE"' <<<"$j" && grep -q '"CONTROLLER"' <<<"$j" && ok=1
result "journal fields RUN_ID, CAUSE, CONTROLLER" $ok "" "$(grep '"RUN_ID"' <<<"$j" | tail -1 | grep -o '"\(RUN_ID\|CAUSE\|STATE\|CONTROLLER\|PRIORITY\)":"[^"]*"' | tr '\n' ' ')"
dup=$(journalctl -u fofpidd -u plant-sim -o cat --no-pager | grep -cE '^[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:.]+Z' || true)
result "no second timestamp in the journal" "$([ "$dup" = 0 ] && echo 1 || echo 0)" "" "$dup lines start with a timestamp of their own"

# kill_main SIGNAL: signals fofpidd's main process; refuses when there is none (MainPID=0
# would signal this script's own process group).
kill_main() {
  local p
  p=$(prop fofpidd MainPID)
  [ "${p:-0}" -gt 1 ] && kill "$1" "$p"
}

# 6. kill -9: Restart=on-failure brings it back (RestartSec=1s).
pid=$(prop fofpidd MainPID)
t=$(now_ms)
kill_main -9
if wait_for 15 restarted 1 "$pid"; then
  result "restart after kill -9" 1 $(($(now_ms) - t)) "NRestarts=1, new pid $(prop fofpidd MainPID)"
else
  result "restart after kill -9" 0 $(($(now_ms) - t)) "NRestarts=$(prop fofpidd NRestarts) $(prop fofpidd ActiveState)"
fi

# 7. SIGSTOP: no WATCHDOG=1 for WatchdogSec=2s → killed and restarted.
pid=$(prop fofpidd MainPID)
t=$(now_ms)
kill_main -STOP
if wait_for 20 restarted 2 "$pid"; then
  ms=$(($(now_ms) - t))
  wd=$(journalctl -u fofpidd -o cat --no-pager | grep -c 'Watchdog timeout' || true)
  result "watchdog restart after SIGSTOP" "$([ "$wd" -ge 1 ] && echo 1 || echo 0)" $ms "NRestarts=2; journal: $wd 'Watchdog timeout' line(s)"
else
  result "watchdog restart after SIGSTOP" 0 $(($(now_ms) - t)) "NRestarts=$(prop fofpidd NRestarts) $(prop fofpidd ActiveState)"
fi

# 8. Root against the service user's files: a permission message at once, not a timeout.
t=$(now_ms)
o=$(fofpidctl status 2>&1)
rc=$?
ms=$(($(now_ms) - t))
ok=0
[ $rc != 0 ] && grep -q "permission denied" <<<"$o" && [ $ms -lt 1000 ] && ok=1
result "root's status: permission message" $ok $ms "exit $rc: $o"

# 9. After both restarts the next run is VALID.
valid_run "VALID run after the restarts"

# 10. Stop: SIGTERM, exit 0.
t=$(now_ms)
systemctl stop fofpidd
ms=$(($(now_ms) - t))
ok=0
[ "$(prop fofpidd Result)" = success ] && [ "$(prop fofpidd ExecMainStatus)" = 0 ] && ok=1
result "systemctl stop fofpidd" $ok $ms "Result=$(prop fofpidd Result) ExecMainStatus=$(prop fofpidd ExecMainStatus)"
t=$(now_ms)
systemctl stop plant-sim
ms=$(($(now_ms) - t))
ok=0
[ "$(prop plant-sim Result)" = success ] && [ "$(prop plant-sim ExecMainStatus)" = 0 ] && ok=1
result "systemctl stop plant-sim" $ok $ms "Result=$(prop plant-sim Result) ExecMainStatus=$(prop plant-sim ExecMainStatus)"

journalctl -b --no-pager >"$out/journal.txt" 2>&1
systemctl status --no-pager fofpidd plant-sim >"$out/units.txt" 2>&1
journalctl -u fofpidd -u plant-sim -o json --no-pager >"$out/journal-units.json" 2>&1
result "finished" 1 "" ""
