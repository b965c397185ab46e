#!/bin/bash
# The merge of an apf-arm study's shards into OUT/all, as a Slurm job.
#
# submit.sh submits it with --dependency=afterany on the array, so it runs once every task has
# ended, however they ended, and never waits forever on a shard that failed. It checks the
# shards itself: when some are unfinished it lists them, says how to resume, and exits 1
# (`apf-arm merge` refuses an incomplete or interrupted set and writes nothing).
#
#SBATCH --job-name=apf-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00

# ---- parameters (environment overrides; submit.sh sets them) --------------------------
OUT=${OUT:?set OUT to the study directory (the one holding shard-1 .. shard-N)}
SHARDS=${SHARDS:-8}
APF_ARM=${APF_ARM:-apf-arm}
# ---------------------------------------------------------------------------------------

set -u
missing=()
for K in $(seq 1 "$SHARDS"); do
    D="$OUT/shard-$K"
    if [ -f "$D/journal.jsonl" ]; then
        missing+=("$K (interrupted: $(wc -l < "$D/journal.jsonl") records in its journal)")
    elif [ ! -f "$D/summary.json" ]; then
        missing+=("$K (not finished)")
    fi
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "apf-merge: ${#missing[@]} of $SHARDS shard(s) unfinished:" >&2
    printf '  shard %s\n' "${missing[@]}" >&2
    echo "apf-merge: resubmit them and a new merge with: submit.sh --resume $OUT" >&2
    exit 1
fi
shards=()
for K in $(seq 1 "$SHARDS"); do shards+=("$OUT/shard-$K"); done
exec "$APF_ARM" merge "${shards[@]}" --out "$OUT/all"
