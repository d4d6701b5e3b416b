#!/bin/bash
# A Slurm job array that runs one experiment in 16 shards.
#   sbatch --array=0-15 docs/cluster/sweep.slurm dense
# then, when all are done:
#   target/release/xtask sweep merge dense --out "$OUT" && target/release/xtask sweep report dense --out "$OUT"
#SBATCH --job-name=mapf-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=16G
#SBATCH --time=24:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail
EXPERIMENT=${1:?give the experiment name}
REPO=${REPO:-$SLURM_SUBMIT_DIR}
OUT=${OUT:-$REPO/target/sweeps/$EXPERIMENT}
# The shard comes from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT; a shard that was
# cut short resumes when resubmitted (sbatch --array=7 ...).
exec "$REPO/target/release/xtask" sweep run "$EXPERIMENT" --out "$OUT" \
    --bench-dir "${MAPF_BENCHMARKS:-$REPO/data/benchmarks}"
