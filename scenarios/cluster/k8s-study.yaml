# An apf-arm study as a Kubernetes Indexed Job: one pod per shard, results on a shared volume.
#
#   kubectl apply -f k8s-study.yaml
#   kubectl get pods -l job-name=apf-study -w                        # watch
#   kubectl wait --for=condition=complete --timeout=24h job/apf-study
#   kubectl apply -f k8s-merge.yaml                                  # then merge (see that file)
#
# Parameters: the ConfigMap below, and `completions`/`parallelism` of the Job, which must equal
# SHARDS. The image must hold the apf-arm binary on its PATH and the scenario file at SCENARIO
# (e.g. the repository's scenarios/ and assets/ copied to /opt/apf-arm/); build it from a
# release build of this repository.
#
# A pod that is evicted or preempted gets SIGTERM: the study finishes its trials in progress,
# keeps the rest in its journal and exits 130; the replacement pod resumes the shard. A shard
# whose scenario is bad exits 2 and fails the whole Job at once (no retries). Needs Kubernetes
# 1.29 or later (backoffLimitPerIndex; validated against the API schemas of 1.30 and 1.37).
apiVersion: v1
kind: ConfigMap
metadata:
  name: apf-study-params
data:
  SCENARIO: /opt/apf-arm/scenarios/conveyor-sphere.toml   # scenario file inside the image
  TRIALS: "10000"                                          # trials in the whole study
  SEED: "1"                                                # the study's seed
  SHARDS: "8"                                              # = completions = parallelism below
  THREADS: "2"                                             # = the CPU request below
  OUT: /results/study-sphere                               # shard-K/ and all/ go here
  STUDY_ARGS: ""                                           # more flags, e.g. "--kinematic"
---
# Every pod writes to the same volume: it needs a storage class with ReadWriteMany (NFS,
# CephFS, a cloud file store). Delete this object if you bring your own claim of that name.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: study-results
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: apf-study
spec:
  completionMode: Indexed     # each pod gets JOB_COMPLETION_INDEX = 0 .. completions-1
  completions: 8              # = SHARDS
  parallelism: 8
  backoffLimitPerIndex: 3     # a shard is retried (and resumes) up to 3 times
  podFailurePolicy:
    rules:
    - action: FailJob         # exit 2: bad input or usage; retrying cannot help
      onExitCodes: { containerName: study, operator: In, values: [2] }
    - action: Ignore          # evicted, preempted, drained: retry without counting it
      onPodConditions: [{ type: DisruptionTarget, status: "True" }]
  template:
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120   # time for the trials in progress to finish after SIGTERM
      containers:
      - name: study
        image: registry.example.com/apf-arm:0.1.0
        envFrom: [{ configMapRef: { name: apf-study-params } }]
        resources:
          requests: { cpu: "2", memory: 1Gi }
          limits: { cpu: "2", memory: 2Gi }
        command: ["/bin/sh", "-c"]
        args:
        - |
          set -eu
          K=$((JOB_COMPLETION_INDEX + 1))          # shards are numbered from 1
          DIR="$OUT/shard-$K"
          mkdir -p "$OUT"
          if [ -f "$DIR/journal.jsonl" ]; then      # an earlier pod was interrupted
            exec apf-arm study --resume "$DIR" --threads "$THREADS" --quiet
          elif [ -f "$DIR/summary.json" ]; then     # done already
            exit 0
          else
            exec apf-arm study "$SCENARIO" --trials "$TRIALS" --seed "$SEED" \
              --shard "$K/$SHARDS" --threads "$THREADS" --quiet --out "$DIR" $STUDY_ARGS
          fi
        volumeMounts:
        - { name: results, mountPath: /results }
      volumes:
      - name: results
        persistentVolumeClaim: { claimName: study-results }
