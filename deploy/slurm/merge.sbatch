#!/usr/bin/env bash
#SBATCH --job-name=beenav-merge
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
# The merge after the shards of reproduce.sbatch (queued by submit.sh with
# --dependency=afterok:<array job>): the partials under $BEENAV_OUT/partials
# → $BEENAV_OUT/results (table1.md, results.json, the CSVs and figures),
# then check-reproduce on it. Same environment as reproduce.sbatch.
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"

xtask=${BEENAV_XTASK:-target/release/xtask}
out=${BEENAV_OUT:-target/reproduce-slurm}
threads=()
[ -n "${SLURM_CPUS_PER_TASK:-}" ] && threads=(--threads "$SLURM_CPUS_PER_TASK")

echo "merge.sbatch: on $(hostname): $xtask merge --out $out/results $out/partials"
"$xtask" merge "${threads[@]}" --out "$out/results" "$out/partials"
"$xtask" check-reproduce "$out/results"
