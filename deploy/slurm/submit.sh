#!/usr/bin/env bash
# Submit `cargo xtask reproduce` to Slurm as a job array of N shards plus a
# merge job that runs once every shard has succeeded
# (--dependency=afterok:<array>; cancelled if one fails).
#
#   deploy/slurm/submit.sh [--shards N] [--quick] [--runs R] [--cpus-per-task C]
#                          [--out DIR] [--wait] [--no-build]
#
# Run it from anywhere inside the repository on a login node; it builds the
# xtask binary once (`cargo build --release -p xtask`, skipped with
# --no-build or when BEENAV_XTASK names a binary) so the compute nodes only
# run it; the repository (and target/) must be on a filesystem they share.
# Results: DIR/results (table1.md, results.json, figures), partials in
# DIR/partials, logs in DIR/logs. --wait blocks until the merge has finished
# and exits with its status. Partition, account, QOS: Slurm's own SBATCH_*
# environment variables (SBATCH_PARTITION=…, SBATCH_ACCOUNT=…).
set -euo pipefail
cd "$(dirname "$0")/../.."
here=deploy/slurm

shards=4 cpus=2 out=target/reproduce-slurm wait=() build=1
export BEENAV_QUICK=${BEENAV_QUICK:-0}
while [ $# -gt 0 ]; do
    case $1 in
        --shards) shards=$2; shift 2 ;;
        --quick) BEENAV_QUICK=1; shift ;;
        --runs) export BEENAV_RUNS=$2; shift 2 ;;
        --cpus-per-task) cpus=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --wait) wait=(--wait); shift ;;
        --no-build) build=0; shift ;;
        -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
        *) echo "submit.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case $shards in ''|*[!0-9]*|0) echo "submit.sh: --shards needs a positive integer" >&2; exit 2 ;; esac

if [ -z "${BEENAV_XTASK:-}" ]; then
    [ "$build" = 1 ] && cargo build --release --package xtask
    BEENAV_XTASK=$PWD/target/release/xtask
fi
export BEENAV_XTASK
[ -x "$BEENAV_XTASK" ] || { echo "submit.sh: no xtask binary at $BEENAV_XTASK" >&2; exit 2; }
mkdir -p "$out/partials" "$out/logs"
export BEENAV_OUT=$(cd "$out" && pwd)
if compgen -G "$BEENAV_OUT/partials/partial-*.json" > /dev/null; then
    echo "submit.sh: $BEENAV_OUT/partials already holds partials of an earlier sweep; remove them or choose another --out" >&2
    exit 2
fi

array=$(sbatch --parsable --array="0-$((shards - 1))" --cpus-per-task="$cpus" \
    --output="$BEENAV_OUT/logs/%x-%A_%a.out" "$here/reproduce.sbatch")
array=${array%%;*}
echo "submit.sh: shards: job array $array (0-$((shards - 1)))"
merge_status=0
sbatch --parsable "${wait[@]}" --dependency="afterok:$array" --kill-on-invalid-dep=yes \
    --cpus-per-task="$cpus" --output="$BEENAV_OUT/logs/%x-%j.out" "$here/merge.sbatch" \
    > "$BEENAV_OUT/logs/merge-job-id" || merge_status=$?
merge=$(head -n 1 "$BEENAV_OUT/logs/merge-job-id")
echo "submit.sh: merge: job ${merge%%;*} (after $array); results in $BEENAV_OUT/results"
exit "$merge_status"
