#!/bin/bash
# A check of scenarios/cluster/ on a real (single-node, private) Slurm: not part of
# `cargo test`; run it by hand as root on a Debian machine:
#
#   tests/cluster/slurm.sh [WORKDIR]
#
# It installs Debian's slurm-wlm and munge if missing, starts munged and a private slurmctld
# and slurmd on loopback (ports 16817/16818, state in WORKDIR), then as a user would:
#   1. submit.sh: a study of 4 shards (conveyor-sphere, physics, TRIALS trials, seed 5) and
#      its merge;
#   2. interrupts shard 2 while it runs (scancel --signal=INT --batch): the task must end with
#      exit code 130 and keep its journal, and the merge must refuse the set, naming shard 2;
#   3. submit.sh --resume: only shard 2 and a new merge run; the merge must succeed;
#   4. runs the same study unsharded and compares: trials.jsonl, trials.csv, study.json and
#      summary.json must be identical apart from the timing and host fields.
# Exit 0 when all of that holds. Slurm's daemons are stopped at the end.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
WORK=${1:-$(mktemp -d /tmp/apf-slurm.XXXXXX)}
mkdir -p "$WORK"; WORK=$(cd "$WORK" && pwd)
TRIALS=${TRIALS:-2000}
say() { echo "== $*"; }
fail() { echo "FAIL: $*" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null
fi
# The binary: APF_ARM_BIN if given, else this checkout's release build (built if needed).
if [ -n "${APF_ARM_BIN:-}" ]; then
    BIN=$APF_ARM_BIN
else
    BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release/apf-arm"
    (cd "$ROOT" && cargo build --release --quiet)
fi

say "starting munge and a private Slurm in $WORK"
[ -f /etc/munge/munge.key ] || (mungekey --create 2>/dev/null || /usr/sbin/create-munge-key -f)
mkdir -p /run/munge && chown munge:munge /run/munge && chmod 755 /run/munge
pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged
HOST=$(hostname -s)
CPUS=$(nproc)
MEM=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p "$WORK/slurm/ctld" "$WORK/slurm/d"
export SLURM_CONF="$WORK/slurm/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=apfcheck
SlurmctldHost=$HOST
SlurmctldPort=16817
SlurmdPort=16818
CommunicationParameters=NoCtldInAddrAny
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$WORK/slurm/ctld
SlurmdSpoolDir=$WORK/slurm/d
SlurmctldPidFile=$WORK/slurm/slurmctld.pid
SlurmdPidFile=$WORK/slurm/slurmd.pid
SlurmctldLogFile=$WORK/slurm/slurmctld.log
SlurmdLogFile=$WORK/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MinJobAge=3600
NodeName=$HOST CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=check Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
stop() {
    [ -f "$WORK/slurm/slurmd.pid" ] && kill "$(cat "$WORK/slurm/slurmd.pid")" 2>/dev/null || true
    [ -f "$WORK/slurm/slurmctld.pid" ] && kill "$(cat "$WORK/slurm/slurmctld.pid")" 2>/dev/null || true
}
trap stop EXIT
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do sinfo -h -o '%T' 2>/dev/null | grep -qx idle && break; sleep 1; done
sinfo -h -o '%T' | grep -qx idle || fail "the node did not come up (see $WORK/slurm/*.log)"
sinfo

# Wait until none of the given jobs is queued or running.
wait_jobs() {
    for _ in $(seq 1800); do
        [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
        sleep 1
    done
    fail "jobs $1 did not end in 30 minutes"
}
job_field() { scontrol show job "$1" | tr ' ' '\n' | sed -n "s/^$2=//p" | head -1; }

OUT="$WORK/study"
SCENARIO="$ROOT/scenarios/conveyor-sphere.toml"
say "1. submit.sh: $TRIALS trials in 4 shards"
sub=$(SCENARIO="$SCENARIO" TRIALS=$TRIALS SEED=5 SHARDS=4 CPUS=1 OUT="$OUT" APF_ARM="$BIN" \
    "$ROOT/scenarios/cluster/submit.sh")
echo "$sub"
jid=$(echo "$sub" | sed -n 's/.*as array job \([0-9]*\).*/\1/p')
mid=$(echo "$sub" | sed -n 's/.*the merge as job \([0-9]*\).*/\1/p')
[ -n "$jid" ] && [ -n "$mid" ] || fail "submit.sh printed no job ids"

say "2. interrupting shard 2 once its journal holds records"
for _ in $(seq 600); do
    [ -s "$OUT/shard-2/journal.jsonl" ] && [ "$(wc -l < "$OUT/shard-2/journal.jsonl")" -ge 20 ] && break
    sleep 0.2
done
[ -s "$OUT/shard-2/journal.jsonl" ] || fail "shard 2 never started"
scancel --signal=INT --batch "${jid}_2" || true   # (22.05 reports an error, but delivers it)
wait_jobs "$jid,$mid"
code=$(job_field "${jid}_2" ExitCode); state=$(job_field "${jid}_2" JobState)
echo "shard 2: JobState=$state ExitCode=$code; journal: $(wc -l < "$OUT/shard-2/journal.jsonl") records"
[ "$code" = "130:0" ] || fail "the interrupted task's exit code is $code, not 130:0"
[ -f "$OUT/shard-2/journal.jsonl" ] || fail "the interrupted shard lost its journal"
for k in 1 3 4; do [ -f "$OUT/shard-$k/summary.json" ] || fail "shard $k did not finish"; done
echo "merge job: JobState=$(job_field "$mid" JobState) ExitCode=$(job_field "$mid" ExitCode)"
cat "$OUT"/logs/apf-merge-"$mid".out
grep -q "shard 2 (interrupted" "$OUT"/logs/apf-merge-"$mid".out || fail "the merge did not name shard 2"
[ ! -e "$OUT/all/summary.json" ] || fail "the merge wrote an incomplete study"

say "3. submit.sh --resume"
sub=$("$ROOT/scenarios/cluster/submit.sh" --resume "$OUT")
echo "$sub"
echo "$sub" | grep -q "submitted shards 2 of 4" || fail "--resume did not resubmit exactly shard 2"
jid2=$(echo "$sub" | sed -n 's/.*as array job \([0-9]*\).*/\1/p')
mid2=$(echo "$sub" | sed -n 's/.*the merge as job \([0-9]*\).*/\1/p')
wait_jobs "$jid2,$mid2"
grep -h "resuming" "$OUT"/logs/apf-study-"$jid2"_2.out || true
[ "$(job_field "$mid2" ExitCode)" = "0:0" ] || { cat "$OUT"/logs/apf-merge-"$mid2".out; fail "the merge after --resume failed"; }
cat "$OUT"/logs/apf-merge-"$mid2".out
"$ROOT/scenarios/cluster/submit.sh" --resume "$OUT" | grep -q "complete and merged" || fail "a second --resume wanted to run more"

say "4. the same study unsharded"
t0=$(date +%s.%N)
"$BIN" study "$SCENARIO" --trials "$TRIALS" --seed 5 --threads "$CPUS" --quiet --out "$WORK/unsharded" >/dev/null
echo "unsharded: $(python3 -c "print(f'{$(date +%s.%N) - $t0:.1f}')") s on $CPUS thread(s)"
python3 - "$OUT/all" "$WORK/unsharded" <<'PY'
import csv, json, sys
a, b = sys.argv[1], sys.argv[2]
VARY = {"plan_time_s"}
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k not in VARY | {"timing", "host"}}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
bad = []
ja = [strip(json.loads(l)) for l in open(f"{a}/trials.jsonl")]
jb = [strip(json.loads(l)) for l in open(f"{b}/trials.jsonl")]
if ja != jb: bad.append("trials.jsonl")
def rows(d):
    r = list(csv.DictReader(open(f"{d}/trials.csv")))
    for x in r:
        for k in VARY: x.pop(k, None)
    return r
if rows(a) != rows(b): bad.append("trials.csv")
if json.load(open(f"{a}/study.json")) != json.load(open(f"{b}/study.json")): bad.append("study.json")
sa, sb = json.load(open(f"{a}/summary.json")), json.load(open(f"{b}/summary.json"))
if strip(sa) != strip(sb): bad.append("summary.json")
print(f"compared {len(ja)} records: " + ("identical apart from timing and host fields" if not bad else "DIFFER: " + ", ".join(bad)))
print("merged timing:", json.dumps(sa["timing"]))
sys.exit(1 if bad else 0)
PY
say "OK: submit, interrupt (130), merge refused, resume, merge = the unsharded study"
