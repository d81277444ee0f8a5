#!/usr/bin/env bash
# The Slurm sweep tested for real (`cargo xtask test-cluster` runs it): a
# single-node cluster on this machine (cluster.sh), a small grid submitted
# as an array job of 3 shards plus a dependent merge job, and the merged
# results compared byte for byte with one unsharded run.
#
#   TAWDI=path/to/tawdi examples/slurm/test-sweep.sh [WORKDIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tawdi=$(realpath "${TAWDI:?TAWDI must name the tawdi binary}")
work=$(realpath -m "${1:-$(mktemp -d /tmp/tawdi-slurm.XXXXXX)}")
mkdir -p "$work"
# The daemons run as the munge and slurm users: their state lives under /tmp,
# which they can reach (a work dir under /root would not be).
cluster=$(mktemp -d /tmp/tawdi-cluster.XXXXXX)
chmod 0755 "$cluster"
out="$work/sharded"
grid=(--task reaching --seeds 3 --iterations 2 --epochs 5 --methods TAW-DI,DARTo,BCo --quiet)
shards=3
t0=$(date +%s)

trap '"$here/cluster.sh" stop "$cluster"; rm -rf "$cluster"' EXIT
"$here/cluster.sh" start "$cluster"
export SLURM_CONF="$cluster/slurm.conf"

cd "$work"
a=$(TAWDI=$tawdi sbatch --parsable --export=ALL --array=0-$((shards - 1)) \
    --output="$work/shard-%a.log" "$here/sweep.sbatch" "$out" "${grid[@]}")
m=$(TAWDI=$tawdi sbatch --parsable --export=ALL --dependency=afterok:"$a" \
    --output="$work/merge.log" "$here/sweep.sbatch" "$out" merge)
echo "[slurm] submitted array job $a (shards 0..$((shards - 1))) and merge job $m"
for _ in $(seq 600); do
    [[ -z $(squeue -h -j "$a,$m" 2>/dev/null) ]] && break
    sleep 1
done
if [[ -n $(squeue -h -j "$a,$m" 2>/dev/null) ]]; then
    echo "[slurm] jobs still queued after 600 s:" >&2
    squeue >&2
    scancel "$a" "$m" || true
    exit 1
fi
for f in "$work"/shard-*.log "$work"/merge.log; do
    echo "--- $(basename "$f")"
    cat "$f"
done
t1=$(date +%s)

"$tawdi" reproduce "${grid[@]}" --out "$work/whole"
if diff -r "$work/whole" "$out/merged"; then
    echo "[slurm] merged shards == unsharded run, byte for byte ($(ls "$out/merged" | wc -l) files); cluster run $((t1 - t0)) s"
else
    echo "[slurm] merged shards differ from the unsharded run" >&2
    exit 1
fi
