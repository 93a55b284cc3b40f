#!/usr/bin/env bash
# The Slurm job array of deploy/slurm/sweep-array.sh on a real single-node Slurm: Debian's
# slurm-wlm and munge, started here in a private network namespace (loopback only), three
# array tasks, their shards merged with `fofpidctl sweep merge` and compared byte for byte
# with the same sweep unsharded. .ci/run calls it after the tests.
#
#   scripts/slurm-single-node.sh [FOFPIDCTL]     (default target/release/fofpidctl; root)
#
# Needs root (it installs slurm-wlm and munge if missing, and makes a network namespace).
# When something it needs is missing or a daemon does not start, it says what and why and
# exits 0: a skip, visibly, not a failure. A mismatch, a job that fails or times out exits 1.
set -uo pipefail
cd "$(dirname "$0")/.."
ctl=$(realpath "${1:-target/release/fofpidctl}")
skip() { echo "slurm: SKIPPED: $*"; exit 0; }
fail() { echo "slurm: FAILED: $*"; exit 1; }

[ -x "$ctl" ] || skip "no fofpidctl at $ctl (build it first)"
[ "$(id -u)" = 0 ] || skip "needs root (daemons, a network namespace, apt-get); running as $(id -un)"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "slurm: installing slurm-wlm and munge"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null) \
    || skip "could not install slurm-wlm and munge with apt-get"
fi
for c in slurmctld slurmd munged sbatch squeue ip; do
  command -v "$c" >/dev/null || skip "$c not found after installing"
done

dir=$(mktemp -d)   # private: 0700, never a predictable shared path
ns="fofpid-slurm-$$"
veth=""
cleanup() {
  ip netns pids "$ns" 2>/dev/null | xargs -r kill 2>/dev/null
  sleep 0.5
  ip netns pids "$ns" 2>/dev/null | xargs -r kill -9 2>/dev/null
  ip netns del "$ns" 2>/dev/null
  ip link del "$veth" 2>/dev/null
  rm -rf "$dir"
}
trap cleanup EXIT
ip netns add "$ns" 2>/dev/null || skip "cannot make a network namespace (ip netns add)"
ip netns exec "$ns" ip link set lo up || skip "cannot bring up loopback in the namespace"
# Slurm resolves its listening address with AI_ADDRCONFIG, which finds none on loopback alone:
# give the namespace one interface with a private address, its peer left down on the host, so
# nothing goes in or out.
veth="fsl$$"
if ip link add "$veth" type veth peer name "${veth}n" 2>/dev/null; then
  ip link set "${veth}n" netns "$ns" &&
    ip netns exec "$ns" ip addr add 10.254.0.1/24 dev "${veth}n" &&
    ip netns exec "$ns" ip link set "${veth}n" up ||
    skip "cannot give the namespace an interface"
else
  skip "cannot make a veth pair for the namespace (ip link add type veth)"
fi
in_ns() { ip netns exec "$ns" "$@"; }

# munge: its own key, socket and files under $dir (the daemons' own checks want the key 0400).
mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/out" "$dir/log"
chmod 0700 "$dir/munge"
dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
chmod 0400 "$dir/munge/munge.key"
sock="$dir/munge/munge.socket"
in_ns munged --force --key-file="$dir/munge/munge.key" --socket="$sock" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
  --seed-file="$dir/munge/munged.seed" \
  || skip "munged did not start: $(tail -n 3 "$dir/log/munged.log" 2>/dev/null)"

# The node is this host (slurmctld accepts only its own name as the controller), reached on
# loopback inside the namespace.
node=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
cat >"$dir/slurm.conf" <<EOF
ClusterName=fofpid
MailProg=/bin/true
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SchedulerType=sched/backfill
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=60 State=UP
EOF
# slurmd initialises a cgroup plugin whatever the plugins above: name the one this machine
# mounts (v2 where /sys/fs/cgroup is cgroup2, else v1), constraining nothing.
if [ "$(stat -f -c %T /sys/fs/cgroup 2>/dev/null)" = cgroup2fs ]; then cg=cgroup/v2; else cg=cgroup/v1; fi
printf 'CgroupPlugin=%s\nCgroupMountpoint=/sys/fs/cgroup\nConstrainCores=no\nConstrainRAMSpace=no\nConstrainDevices=no\n' \
  "$cg" >"$dir/cgroup.conf"
export SLURM_CONF="$dir/slurm.conf"
in_ns env SLURM_CONF="$SLURM_CONF" slurmctld -f "$SLURM_CONF" \
  || skip "slurmctld did not start: $(tail -n 3 "$dir/log/slurmctld.log" 2>/dev/null)"
in_ns env SLURM_CONF="$SLURM_CONF" slurmd -f "$SLURM_CONF" -N "$node" \
  || skip "slurmd did not start: $(tail -n 3 "$dir/log/slurmd.log" 2>/dev/null)"
# Every wait has a deadline: the node must come up within 60 s.
up=""
for _ in $(seq 1 60); do
  if in_ns env SLURM_CONF="$SLURM_CONF" timeout 5 sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    up=yes
    break
  fi
  sleep 1
done
[ -n "$up" ] || skip "the node did not come up within 60 s: $(in_ns env SLURM_CONF="$SLURM_CONF" timeout 5 sinfo -h -N 2>&1 | head -1); slurmctld: $(tail -n 2 "$dir/log/slurmctld.log" 2>/dev/null); slurmd: $(tail -n 2 "$dir/log/slurmd.log" 2>/dev/null)"
echo "slurm: single-node cluster up ($(slurmctld -V), $cpus CPUs, node $node)"

sweep=(--controllers fofpd-fopid,fofpd-i --gains tuned --param payload --from -50 --to 100 --points 36 --no-plot)
cd "$dir/out" || fail "no output directory"
start=$(date +%s)
# Three array tasks, each one shard; --wait returns when all are done, with the array's exit.
in_ns env SLURM_CONF="$SLURM_CONF" SHARDS=3 OUT="$dir/out/payload" FOFPIDCTL="$ctl" \
  SWEEP_ARGS="${sweep[*]}" timeout 600 sbatch --wait --array=0-2 --cpus-per-task="$cpus" \
  "$OLDPWD/deploy/slurm/sweep-array.sh" >"$dir/log/sbatch.txt" 2>&1
rc=$?
cat "$dir/log/sbatch.txt"
[ $rc = 0 ] || fail "the job array ended with $rc; task logs: $(tail -n 5 "$dir"/out/fofpid-sweep-*.log 2>/dev/null)"
n=$(ls "$dir"/out/payload.shard-*.json 2>/dev/null | wc -l)
[ "$n" = 3 ] || fail "$n shard files, expected 3"
# Each task's log shows its progress (24 of the 72 runs each), as log lines, not a bar.
for log in "$dir"/out/fofpid-sweep-*.log; do
  grep -qE 'INFO .*[0-9]+/24 runs' "$log" || fail "no progress line in $log: $(tail -n 3 "$log")"
done
"$ctl" sweep merge "$dir"/out/payload.shard-*.json --no-plot --out "$dir/out/merged" >/dev/null \
  || fail "sweep merge refused the shards"
"$ctl" sweep "${sweep[@]}" --quiet --out "$dir/out/whole" >/dev/null || fail "the unsharded sweep failed"
for ext in csv json; do
  cmp "$dir/out/merged.$ext" "$dir/out/whole.$ext" || fail "merged.$ext differs from the unsharded sweep's"
done
echo "slurm: 3 array tasks in $(($(date +%s) - start)) s, each with its progress in its log; merged CSV and JSON equal the unsharded sweep's, byte for byte ($(wc -l <"$dir/out/whole.csv") CSV lines)"
