#!/usr/bin/env bash
#SBATCH --job-name=tawdi-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=tawdi-sweep-%A_%a.log
#
# A tawdi reproduction (or sweep) as a Slurm array job: array task I runs
# shard I of N of the job grid, then one dependent job merges the shards.
#
#   OUT=/shared/results/excavation
#   A=$(sbatch --parsable --array=0-7 examples/slurm/sweep.sbatch "$OUT" \
#         --task excavation --seeds 20)
#   sbatch --dependency=afterok:$A examples/slurm/sweep.sbatch "$OUT" merge
#
# A sweep file the same way (its grid of configurations × methods × seeds
# is sliced round robin, so every array task gets a share of every
# configuration; the file must be readable on every node):
#
#   A=$(sbatch --parsable --array=0-15 examples/slurm/sweep.sbatch "$OUT" \
#         --sweep examples/sweeps/alpha.toml)
#   sbatch --dependency=afterok:$A examples/slurm/sweep.sbatch "$OUT" merge
#
# The array must be 0..N-1 (a throttle such as --array=0-7%4 is fine): N is
# SLURM_ARRAY_TASK_COUNT. Shard I writes OUT/shard-I; the merge job (not an
# array job) writes OUT/merged, byte for byte what one unsharded
# `tawdi reproduce` writes (for a sweep: a folder per configuration,
# sweep.json and results.md). OUT must be on storage every node sees. The
# binary is `tawdi` on PATH, or the one TAWDI names. Everything after OUT is
# passed to `tawdi reproduce` (a sweep: --sweep sweep.toml).
set -euo pipefail
out=${1:?usage: sweep.sbatch OUT merge | sweep.sbatch OUT REPRODUCE-ARGS...}
shift
tawdi=${TAWDI:-tawdi}
if [[ ${1:-} == merge ]]; then
    exec "$tawdi" merge "$out"/shard-* --out "$out/merged"
fi
: "${SLURM_ARRAY_TASK_ID:?submit with --array=0-(N-1)}" "${SLURM_ARRAY_TASK_COUNT:?}"
exec "$tawdi" reproduce "$@" --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --out "$out/shard-$SLURM_ARRAY_TASK_ID"
