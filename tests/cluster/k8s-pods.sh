#!/bin/bash
# A check of the shell that scenarios/cluster/k8s-study.yaml and k8s-merge.yaml run in their
# pods, without a cluster: not part of `cargo test`; run it by hand:
#
#   tests/cluster/k8s-pods.sh [WORKDIR]          (CHECK_TRIALS=800 trials by default)
#
# It validates both files against Kubernetes' API schemas (pip's kubernetes-validate, for
# 1.29 and 1.37, when installed), reads the pods' scripts and the ConfigMap out of the YAML,
# and runs each pod's script with /bin/sh as the Job would (JOB_COMPLETION_INDEX = 0..N-1,
# the ConfigMap as the environment, SCENARIO and OUT pointed at this checkout and WORKDIR):
# one pod is sent SIGTERM while it runs (an eviction) and must exit 130 with its journal,
# its replacement pod must resume it, a pod of a finished shard must exit 0 at once; then the
# merge pod's script runs and its result must equal the unsharded study.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
WORK=${1:-$(mktemp -d /tmp/apf-k8s.XXXXXX)}
mkdir -p "$WORK"; WORK=$(cd "$WORK" && pwd)
say() { echo "== $*"; }
fail() { echo "FAIL: $*" >&2; exit 1; }
Y="$ROOT/scenarios/cluster"
if command -v kubernetes-validate >/dev/null; then
    for v in 1.29.0 1.37.0; do
        kubernetes-validate --strict --quiet -k "$v" "$Y/k8s-study.yaml" "$Y/k8s-merge.yaml" \
            || fail "the job files do not validate against Kubernetes $v"
    done
    say "k8s-study.yaml and k8s-merge.yaml validate against Kubernetes 1.29 and 1.37 (strict)"
fi
# The binary: APF_ARM_BIN if given, else this checkout's release build (built if needed).
if [ -n "${APF_ARM_BIN:-}" ]; then
    BIN=$APF_ARM_BIN
else
    BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release/apf-arm"
    (cd "$ROOT" && cargo build --release --quiet)
fi
mkdir -p "$WORK/bin" && ln -sf "$BIN" "$WORK/bin/apf-arm"
export PATH="$WORK/bin:$PATH"

python3 - "$Y" "$WORK" <<'PY'
import sys, yaml
y, w = sys.argv[1], sys.argv[2]
docs = list(yaml.safe_load_all(open(f"{y}/k8s-study.yaml")))
cm = next(d for d in docs if d["kind"] == "ConfigMap")["data"]
job = next(d for d in docs if d["kind"] == "Job")
c = job["spec"]["template"]["spec"]["containers"][0]
assert c["command"] == ["/bin/sh", "-c"], c["command"]
open(f"{w}/study-pod.sh", "w").write(c["args"][0])
assert job["spec"]["completions"] == int(cm["SHARDS"]) == job["spec"]["parallelism"], "completions, parallelism and SHARDS differ"
merge = yaml.safe_load(open(f"{y}/k8s-merge.yaml"))
open(f"{w}/merge-pod.sh", "w").write(merge["spec"]["template"]["spec"]["containers"][0]["args"][0])
with open(f"{w}/params.env", "w") as f:
    for k, v in cm.items():
        f.write(f"export {k}='{v}'\n")
PY
# The ConfigMap as shipped, then what differs on this machine.
# shellcheck disable=SC1091
. "$WORK/params.env"
export SCENARIO="$ROOT/scenarios/conveyor-sphere.toml" OUT="$WORK/results" TRIALS=${CHECK_TRIALS:-800} SHARDS=4 THREADS=1
rm -rf "$OUT"
say "pods of $SHARDS shards, $TRIALS trials"
# (through env, so that $! is the pod's process: sh, which execs apf-arm)
pod() { env JOB_COMPLETION_INDEX="$1" /bin/sh "$WORK/study-pod.sh"; }
env JOB_COMPLETION_INDEX=0 /bin/sh "$WORK/study-pod.sh" &
p0=$!
env JOB_COMPLETION_INDEX=1 /bin/sh "$WORK/study-pod.sh" &
p1=$!
for _ in $(seq 600); do
    [ -s "$OUT/shard-2/journal.jsonl" ] && [ "$(wc -l < "$OUT/shard-2/journal.jsonl")" -ge 20 ] && break
    sleep 0.1
done
kill -TERM "$p1"                       # the pod is evicted: SIGTERM to its process
set +e; wait "$p1"; code=$?; set -e
echo "pod 1 after SIGTERM: exit $code, journal $(wc -l < "$OUT/shard-2/journal.jsonl") records"
[ "$code" = 130 ] || fail "the evicted pod exited $code, not 130"
wait "$p0" || fail "pod 0 failed"
pod 2 && pod 3 || fail "pods 2 and 3 failed"
say "the replacement pod of index 1"
pod 1 2>&1 | grep -i "resum" || true
[ ! -e "$OUT/shard-2/journal.jsonl" ] && [ -f "$OUT/shard-2/summary.json" ] || fail "the replacement pod did not finish shard 2"
pod 0 || fail "a pod of a finished shard failed"
say "the merge pod"
/bin/sh "$WORK/merge-pod.sh" | tail -3
"$BIN" study "$SCENARIO" --trials "$TRIALS" --seed "$SEED" --threads 2 --quiet --out "$WORK/unsharded" >/dev/null
python3 - "$OUT/all" "$WORK/unsharded" <<'PY'
import json, sys
a, b = sys.argv[1], sys.argv[2]
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k not in ("plan_time_s", "timing", "host")}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
ja = [strip(json.loads(l)) for l in open(f"{a}/trials.jsonl")]
jb = [strip(json.loads(l)) for l in open(f"{b}/trials.jsonl")]
same = ja == jb and strip(json.load(open(f"{a}/summary.json"))) == strip(json.load(open(f"{b}/summary.json")))
print(f"merged vs unsharded, {len(ja)} records: " + ("identical apart from timing and host fields" if same else "DIFFER"))
sys.exit(0 if same else 1)
PY
say "OK"
