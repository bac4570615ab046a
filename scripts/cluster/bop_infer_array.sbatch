#!/usr/bin/env bash
# One shard of a bop-infer dataset run, as a Slurm array task (sbatch --array=0-(N-1)).
# Every task writes its own CSV; `gigapose bop-merge` joins them (scripts/cluster/slurm_localhost.sh does both).
# The template banks are shared: they are written atomically (a temporary file renamed), so tasks that onboard the
# same object at once only duplicate work.
#
# Environment (exported by the submitter, sbatch --export=ALL):
#   GIGAPOSE_BIN      the gigapose binary
#   DATASET           BOP dataset folder
#   DETECTIONS        CNOS-format detections JSON
#   OUT_DIR           folder of the shard CSVs (shard_<I>.csv) and the shared bank cache (banks/)
#   SHARDS            N, the array size
#   EXTRA_ARGS        more bop-infer options (e.g. "--refine 3 --hypotheses 5")
#SBATCH --job-name=gigapose-bop
#SBATCH --cpus-per-task=1
#SBATCH --output=%x_%A_%a.log
set -euo pipefail
I=${SLURM_ARRAY_TASK_ID:?run as an array task}
# shellcheck disable=SC2086
exec "$GIGAPOSE_BIN" bop-infer --dataset "$DATASET" --detections "$DETECTIONS" \
  --out "$OUT_DIR/shard_$I.csv" --banks "$OUT_DIR/banks" --shard "$I/$SHARDS" --no-progress $EXTRA_ARGS
