#!/bin/bash
# A Slurm job array that runs one experiment in shards, one shard a task:
#   sbatch --array=0-15 docs/cluster/sweep.slurm dense [sweep run options, e.g. --instances 5]
# Submit the same command again to finish what a cancel, a node failure or the time limit
# cut short: each task skips the runs already recorded, and a complete shard ends at once.
# When every task is done:
#   "$XTASK" sweep merge dense --out "$OUT" && "$XTASK" sweep report dense --out "$OUT"
# `cargo xtask cluster-test` runs this script on a one-node Slurm (docs/sweeps.md).
#
# What to change for a cluster (or override on the command line: sbatch --time=2:00:00 ...):
##SBATCH --partition=compute
#SBATCH --job-name=mapf-sweep
# whole cores for the largest thread count of the experiment
#SBATCH --cpus-per-task=2
# the experiment's memory_limit_mb, plus about 100 MB for the sweep itself
#SBATCH --mem=16G
# one shard's runs: its share of the runs times the time limit, plus a margin
#SBATCH --time=24:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail
EXPERIMENT=${1:?give the experiment name}
shift
# REPO: the repository, on a file system every node sees (default: where sbatch ran).
# XTASK: the xtask built once for every node (cargo build --release -p xtask).
# OUT: the results folder, shared too.
REPO=${REPO:-$SLURM_SUBMIT_DIR}
XTASK=${XTASK:-$REPO/target/release/xtask}
OUT=${OUT:-$REPO/target/sweeps/$EXPERIMENT}
# The shard is this task's SLURM_ARRAY_TASK_ID among SLURM_ARRAY_TASK_COUNT tasks. To
# submit only some tasks again (sbatch --array=7 ...), give the first submission's task
# count as SHARDS=16: the new array's own count would be 1.
SHARD=()
if [[ -n ${SHARDS:-} ]]; then
    SHARD=(--shard "$SLURM_ARRAY_TASK_ID/$SHARDS")
fi
exec "$XTASK" sweep run "$EXPERIMENT" --out "$OUT" \
    --bench-dir "${MAPF_BENCHMARKS:-$REPO/data/benchmarks}" "${SHARD[@]}" "$@"
