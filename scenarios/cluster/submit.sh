#!/bin/bash
# Submit an apf-arm study to Slurm as an array of shards plus a merge, or resubmit what is
# unfinished. Run it on the cluster's login node, from anywhere.
#
#   SCENARIO=scenarios/conveyor-sphere.toml TRIALS=10000 SHARDS=8 OUT=/shared/study scenarios/cluster/submit.sh
#   scenarios/cluster/submit.sh --resume /shared/study     # resubmit unfinished shards and a new merge
#
# The parameters below come from the environment; submit.sh makes the paths absolute, checks
# them (the scenario is loaded once by `apf-arm inspect`; the CPUs per task must exist on a node
# of the partition), writes them to OUT/submit.env for --resume, creates OUT/logs, submits
# slurm-study.sh as an array (tasks 1..SHARDS, one shard each) and slurm-merge.sh with
# --dependency=afterany on the array, and prints the commands to watch them. OUT must be on a
# filesystem that every node sees.
#
# Exit codes: 0 submitted (or nothing left to do); 2 a bad parameter (the message says which).

# ---- parameters ---------------------------------------------------------------------------
SCENARIO=${SCENARIO:-}                  # scenario file (required unless --resume)
TRIALS=${TRIALS:-10000}                 # trials in the whole study
SEED=${SEED:-1}                         # the study's seed
SHARDS=${SHARDS:-8}                     # shards = array tasks
CPUS=${CPUS:-2}                         # CPUs per task (= the study's --threads)
TIME=${TIME:-01:00:00}                  # time limit per task (the task is interrupted 5-6 min before)
PARTITION=${PARTITION:-}                # Slurm partition (empty: the cluster's default)
OUT=${OUT:-study}                       # the study directory (shard-K/, all/, logs/, submit.env)
APF_ARM=${APF_ARM:-}                    # the binary (default: apf-arm on PATH, else this checkout's target/release/apf-arm)
STUDY_ARGS=${STUDY_ARGS:-}              # more `apf-arm study` flags, e.g. "--kinematic --planners improved-apf,rrt-connect"
# -------------------------------------------------------------------------------------------

set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
die() { echo "submit.sh: $*" >&2; exit 2; }

RESUME=
case "${1:-}" in
    -h|--help) sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --resume)
        [ $# -eq 2 ] || die "usage: submit.sh --resume OUT"
        RESUME=$(cd "$2" 2>/dev/null && pwd) || die "--resume $2: no such directory"
        [ -f "$RESUME/submit.env" ] || die "--resume $2: no submit.env (was the study submitted with submit.sh?)"
        # shellcheck disable=SC1091
        . "$RESUME/submit.env"
        ;;
    "") ;;
    *) die "unknown argument '$1' (see --help)" ;;
esac
command -v sbatch >/dev/null || die "sbatch not found: run this on a Slurm login node"

if [ -z "$RESUME" ]; then
    [ -n "$SCENARIO" ] || die "SCENARIO: not set (the scenario file to study)"
    [ -f "$SCENARIO" ] || die "SCENARIO=$SCENARIO: no such file"
    SCENARIO=$(cd "$(dirname "$SCENARIO")" && pwd)/$(basename "$SCENARIO")
    for v in TRIALS SEED SHARDS CPUS; do
        [[ ${!v} =~ ^[0-9]+$ ]] || die "$v=${!v}: expected a whole number"
    done
    [ "$SHARDS" -ge 1 ] && [ "$SHARDS" -le "$TRIALS" ] || die "SHARDS=$SHARDS: expected 1 <= SHARDS <= TRIALS ($TRIALS)"
    [ "$CPUS" -ge 1 ] || die "CPUS=$CPUS: expected at least 1"
    if [ -z "$APF_ARM" ]; then
        APF_ARM=$(command -v apf-arm || true)
        [ -n "$APF_ARM" ] || APF_ARM="$HERE/../../target/release/apf-arm"
    elif [[ $APF_ARM != */* ]]; then
        APF_ARM=$(command -v "$APF_ARM") || die "APF_ARM=$APF_ARM: not on PATH"
    fi
    [ -x "$APF_ARM" ] || die "APF_ARM=$APF_ARM: not an executable (build it with cargo build --release, or set APF_ARM)"
    APF_ARM=$(cd "$(dirname "$APF_ARM")" && pwd)/$(basename "$APF_ARM")
    mkdir -p "$OUT"
    OUT=$(cd "$OUT" && pwd)
    [ ! -e "$OUT/submit.env" ] || die "OUT=$OUT: a study was submitted there already; resubmit it with --resume $OUT, or choose another OUT"
    # Load the scenario once here: a bad file fails now (exit 2, naming the file and field),
    # not in every task.
    "$APF_ARM" inspect "$SCENARIO" >/dev/null || die "SCENARIO=$SCENARIO: apf-arm inspect refused it (see above)"
    tmp="$OUT/submit.env.tmp"
    {
        echo "# written by submit.sh on $(date -u +%Y-%m-%dT%H:%M:%SZ); read by submit.sh --resume"
        for v in SCENARIO TRIALS SEED SHARDS CPUS TIME PARTITION OUT APF_ARM STUDY_ARGS; do
            printf '%s=%q\n' "$v" "${!v}"
        done
    } > "$tmp"
    mv "$tmp" "$OUT/submit.env"
fi

# CPUs per task must fit on a node, else Slurm leaves the array pending (PartitionConfig).
maxcpus=$(sinfo -h ${PARTITION:+-p "$PARTITION"} -o '%c' | tr -d '+' | sort -n | tail -1)
[ -n "$maxcpus" ] || die "PARTITION=${PARTITION:-(default)}: sinfo lists no nodes"
[ "$CPUS" -le "$maxcpus" ] || die "CPUS=$CPUS: the largest node of partition ${PARTITION:-(default)} has $maxcpus CPUs"

# Which shards are left to run.
todo=()
for K in $(seq 1 "$SHARDS"); do
    if [ -f "$OUT/shard-$K/journal.jsonl" ] || [ ! -f "$OUT/shard-$K/summary.json" ]; then
        todo+=("$K")
    fi
done
if [ -n "$RESUME" ]; then
    # Refuse while an earlier submission still has tasks queued or running: they would run
    # the same shards twice.
    if [ -f "$OUT/jobs" ]; then
        live=$(squeue -h -o '%i %T' -j "$(paste -sd, "$OUT/jobs")" 2>/dev/null || true)
        [ -z "$live" ] || die "--resume $OUT: jobs of an earlier submission are still queued or running (scancel them or wait):
$live"
    fi
    if [ ${#todo[@]} -eq 0 ] && [ -f "$OUT/all/summary.json" ]; then
        echo "submit.sh: every shard is complete and merged: $OUT/all"
        exit 0
    fi
fi

mkdir -p "$OUT/logs"
export SCENARIO TRIALS SEED SHARDS OUT APF_ARM STUDY_ARGS
common=(--parsable --export=ALL ${PARTITION:+--partition="$PARTITION"})
dep=()
if [ ${#todo[@]} -gt 0 ]; then
    array=$(IFS=,; echo "${todo[*]}")
    jid=$(sbatch "${common[@]}" --array="$array" --cpus-per-task="$CPUS" --time="$TIME" \
        --output="$OUT/logs/%x-%A_%a.out" "$HERE/slurm-study.sh")
    jid=${jid%%;*}
    echo "$jid" >> "$OUT/jobs"
    dep=(--dependency=afterany:"$jid")
    echo "submitted shards ${array} of $SHARDS as array job $jid"
fi
mid=$(sbatch "${common[@]}" "${dep[@]}" --output="$OUT/logs/%x-%j.out" "$HERE/slurm-merge.sh")
mid=${mid%%;*}
echo "$mid" >> "$OUT/jobs"
echo "submitted the merge as job $mid (runs when the array has ended; writes $OUT/all)"
cat <<MSG
watch:     squeue -j ${jid:+$jid,}$mid
           sacct -j ${jid:+$jid,}$mid --format=JobID,JobName,State,ExitCode,Elapsed
logs:      $OUT/logs/
resubmit:  $HERE/submit.sh --resume $OUT    (after a task ended with 130 or failed: runs only the unfinished shards and a new merge)
MSG
