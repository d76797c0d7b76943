#!/bin/bash
#SBATCH --job-name=kdray-parts
#SBATCH --array=1-16
#SBATCH --cpus-per-task=8
# The parts of scene.toml: task K renders shard K/16 (docs/distributed.md).
# Merge them once all succeeded:
#   job=$(sbatch --parsable scripts/slurm_shards.sh)
#   sbatch --dependency=afterok:"$job" --wrap "kdray merge parts/part-*.exr -o scene.exr"
kdray render scene.toml --shard "${SLURM_ARRAY_TASK_ID}/16" -o "parts/part-${SLURM_ARRAY_TASK_ID}.exr" --quiet
