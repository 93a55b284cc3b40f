#!/usr/bin/env bash
# A `fofpidctl sweep` split over a Slurm job array: each array task computes one shard, and a
# dependent job merges them into exactly the files an unsharded run writes.
#
#   SHARDS=16 OUT=/shared/sweeps/payload sbatch --array=0-15 deploy/slurm/sweep-array.sh
#   sbatch --dependency=afterok:<array job id> --wrap \
#     "fofpidctl sweep merge /shared/sweeps/payload.shard-*.json --out /shared/sweeps/payload"
#
# OUT must be on a file system every node sees. SWEEP_ARGS holds the sweep's definition and
# must be the same for every task (the merge refuses shards of different sweeps). Each task's
# log (fofpid-sweep-JOB_TASK.log) shows its progress: a line at once, then one every 10 s.
#SBATCH --job-name=fofpid-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=1G
#SBATCH --time=00:30:00
#SBATCH --output=fofpid-sweep-%A_%a.log
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=0-(SHARDS-1)}"
SHARDS=${SHARDS:-${SLURM_ARRAY_TASK_COUNT:?set SHARDS}}
OUT=${OUT:?set OUT, a path prefix on a shared file system}
SWEEP_ARGS=${SWEEP_ARGS:---param payload --from -50 --to 100 --points 1024}
FOFPIDCTL=${FOFPIDCTL:-fofpidctl}
# shellcheck disable=SC2086 # SWEEP_ARGS is a list of arguments
exec "$FOFPIDCTL" sweep $SWEEP_ARGS --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --out "${OUT}.shard-${SLURM_ARRAY_TASK_ID}"
