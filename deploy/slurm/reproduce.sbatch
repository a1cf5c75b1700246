#!/usr/bin/env bash
#SBATCH --job-name=beenav-reproduce
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
# One shard of `cargo xtask reproduce` per task of a Slurm job array: task I
# of an array 0-(N-1) flies shard I/N of the (variant, run) pairs and writes
# $BEENAV_OUT/partials/partial-I-of-N.json; `merge.sbatch` (queued by
# `submit.sh` with --dependency=afterok on this array) builds the tables,
# figures and results.json from all N, byte for byte an unsharded run's.
#
# Usually submitted by deploy/slurm/submit.sh; by hand, from the repository
# root, after `cargo build --release -p xtask`:
#   sbatch --array=0-7 deploy/slurm/reproduce.sbatch
#
# Environment (all optional):
#   BEENAV_XTASK  the built xtask binary   [target/release/xtask in the submit dir]
#   BEENAV_OUT    the sweep's directory    [target/reproduce-slurm]
#   BEENAV_QUICK  1: the quick reproduce (2 runs per variant)
#   BEENAV_RUNS   runs per variant         [100, or 2 with BEENAV_QUICK=1]
# The array must be 0-(N-1): N = SLURM_ARRAY_TASK_COUNT shards.
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"

index=${SLURM_ARRAY_TASK_ID:?not a job array task: submit with sbatch --array=0-(N-1)}
count=${SLURM_ARRAY_TASK_COUNT:?not a job array task: submit with sbatch --array=0-(N-1)}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ "${SLURM_ARRAY_TASK_MAX:-$((count - 1))}" != $((count - 1)) ]; then
    echo "reproduce.sbatch: the array must be 0-(N-1) (got ${SLURM_ARRAY_TASK_MIN:-?}-${SLURM_ARRAY_TASK_MAX:-?} with $count tasks)" >&2
    exit 2
fi

xtask=${BEENAV_XTASK:-target/release/xtask}
out=${BEENAV_OUT:-target/reproduce-slurm}
args=(reproduce --shard "$index/$count" --out "$out/partials")
[ "${BEENAV_QUICK:-0}" = 1 ] && args+=(--quick)
[ -n "${BEENAV_RUNS:-}" ] && args+=(--runs "$BEENAV_RUNS")
[ -n "${SLURM_CPUS_PER_TASK:-}" ] && args+=(--threads "$SLURM_CPUS_PER_TASK")

echo "reproduce.sbatch: shard $index/$count on $(hostname): $xtask ${args[*]}"
exec "$xtask" "${args[@]}"
