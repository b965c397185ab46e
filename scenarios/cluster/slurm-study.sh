#!/bin/bash
# One shard of an apf-arm study, as one task of a Slurm array job.
#
# Submit it through submit.sh (next to this file), which sets the parameters below, creates
# the log directory, submits the array and a merge, and resubmits unfinished shards with
# `submit.sh --resume OUT`. Submitting it by hand works too: set the parameters in the
# environment and create the log directory first, e.g.
#     mkdir -p "$OUT/logs"
#     sbatch --array=1-8 --output="$OUT/logs/%x-%A_%a.out" --export=ALL slurm-study.sh
#
# A task that is done (its shard has summary.json and no journal) exits 0 at once; a task
# whose shard was interrupted (journal.jsonl present) resumes it; otherwise it starts it.
# Exit codes: 0 the shard is complete; 130 interrupted (by the signal below, by scancel
# --signal=INT, or a second time), its finished trials are kept: resubmit to resume; 2 bad
# input or usage (the message in the task's log names the file and field); 1 other failure.
#
#SBATCH --job-name=apf-study
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
# SIGINT to the task (the batch shell, which `exec`s apf-arm) 5 minutes before the time
# limit: the trials in progress finish, the rest stay for the resume. Slurm checks its signal
# timers about once a minute, so the signal comes 0-60 s earlier than asked for.
#SBATCH --signal=B:INT@300

# ---- parameters (environment overrides; submit.sh sets them all) ----------------------
SCENARIO=${SCENARIO:?set SCENARIO to the scenario file (an absolute path on a shared filesystem)}
TRIALS=${TRIALS:-10000}                 # trials in the whole study (all shards)
SEED=${SEED:-1}                         # the study's seed
SHARDS=${SHARDS:-8}                     # shards in the study = tasks in the array (1..SHARDS)
OUT=${OUT:?set OUT to the study directory (shared filesystem); shard K goes to OUT/shard-K}
APF_ARM=${APF_ARM:-apf-arm}             # the binary (absolute path, or on the tasks' PATH)
STUDY_ARGS=${STUDY_ARGS:-}              # more `apf-arm study` flags, e.g. "--kinematic --planners a,b"
# ---------------------------------------------------------------------------------------

set -eu
K=${SLURM_ARRAY_TASK_ID:?not a Slurm array task (submit with sbatch --array=1-$SHARDS)}
THREADS=${SLURM_CPUS_PER_TASK:-1}
DIR="$OUT/shard-$K"
echo "apf-study: shard $K/$SHARDS of $SCENARIO, $TRIALS trials, seed $SEED, $THREADS thread(s), host $(hostname), into $DIR"
if [ -f "$DIR/journal.jsonl" ]; then
    exec "$APF_ARM" study --resume "$DIR" --threads "$THREADS" --quiet
elif [ -f "$DIR/summary.json" ]; then
    echo "apf-study: shard $K is complete already ($DIR/summary.json)"
    exit 0
else
    # shellcheck disable=SC2086  # STUDY_ARGS is a list of flags
    exec "$APF_ARM" study "$SCENARIO" --trials "$TRIALS" --seed "$SEED" \
        --shard "$K/$SHARDS" --threads "$THREADS" --quiet --out "$DIR" $STUDY_ARGS
fi
