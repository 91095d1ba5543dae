#!/usr/bin/env bash
# One task of a Slurm array sweep: `sbatch --array=1-N scripts/slurm-sweep.sh SWEEP OUT N`
# runs shard $SLURM_ARRAY_TASK_ID of N into OUT/shard-K; then `sans merge OUT/shard-* --out OUT/all`.
#SBATCH --job-name=sans-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
set -euo pipefail
sweep=$1
out=$2
shards=$3
shift 3
k=${SLURM_ARRAY_TASK_ID:?this script runs as a Slurm array task}
sans=${SANS_BIN:-sans}
"$sans" sweep "$sweep" --shard "$k/$shards" --out "$out/shard-$k" --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
